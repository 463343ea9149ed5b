//! Checkpoint localisation against a [`ReferenceBase`] (paper §3.5–3.6,
//! DESIGN.md §6): offset search, per-method distances, the integral metric
//! D_A (eq. 5), P* = argmin D_A (eq. 7), reliability κ, top-k, the metric
//! offset inside the recognised footprint, and the NCC baseline.
//!
//! # The search (a fixed, documented estimator)
//! The query's central working area (N×N) is compared with N×N windows of
//! each checkpoint's M×M structural image at integer offsets within ±R
//! structural pixels ([`crate::io::base::BaseParams::search_radius_px`]).
//! Coarse to fine (DESIGN.md §6, "choose the offset with a cheap method"):
//!
//! 1. **Stage 1, coarse guide over every candidate**: AM of the z-scored
//!    2-D windows (i.e. ZNCC) on the coarse pyramid level — the structural
//!    images are downsampled once by 2 (N/2 = 16 for N = 32) when the
//!    [`Recognizer`] is made, with the mean and σ of every coarse window —
//!    at every coarse offset (±R/2, step 2 structural pixels). Cheap: one
//!    dot product of (N/2)² samples per offset, in 16-bit fixed point
//!    (fixed.rs: exact integer sums of values rounded to 1/scale).
//! 2. **Shortlist**: the [`SearchOptions::shortlist`] best candidates by
//!    stage-1 AM (ties by index). Only these continue; the others are not
//!    candidates of this search. This is a different estimator from the
//!    full search over every checkpoint (say so: DESIGN.md §6); with
//!    `shortlist = 0` every candidate gets the one-stage guide (a
//!    `coarse_steps × coarse_steps` grid at full resolution and a hill
//!    climb with the step halved down to one pixel).
//! 3. **Full-resolution guide** for each shortlisted checkpoint: a hill
//!    climb with step 1 from the stage-1 offset.
//! 4. **All methods** on the 3×3 neighbourhood (step 1) of the guide's best
//!    offset: a method's distance D_k to the checkpoint is its minimum over
//!    these nine windows; FT members, whose magnitude spectra a one-pixel
//!    shift moves little, at the guide's offset only
//!    (`Recognizer::compared_at`). The guide representation's AM is read
//!    off the guide's full-resolution level (Σ q·w in f64 with the
//!    window's mean and σ: AM of the z-scored window up to rounding,
//!    `Recognizer::by_guide`), so the pruned search does not z-score a
//!    window no other member reads.
//! 5. D̃_k = D_k / scale_k, D_A = Σ_k w_k D̃_k (eq. 5, weights global or per
//!    checkpoint, normalised to sum 1), P* = argmin_i D_A (eq. 7),
//!    κ = (D_(2) − D_(1)) / D_(2).
//! 6. **Metric offset**: ZNCC of the query's working area at the base GSD
//!    against the recognised checkpoint's reference image around the
//!    guide's offset, with a parabola through the peak for sub-pixel.
//!
//! # Pruning (exact within the search)
//! With [`SearchOptions::pruning`], the search runs in two passes
//! (prune.rs). First, at every shortlisted checkpoint, the *leading*
//! members: the appearance-invariant one and the cheap methods (AM, DM, FT,
//! WT) of weight w_k ≥ [`LEAD_WEIGHT`]; their part of D_A bounds it
//! below. Then the checkpoints by increasing bound: the other cheap methods
//! exactly, DTW and DDTW bounded below by max(LB_Kim, LB_Keogh) (the
//! query's envelope against each window) and evaluated with early
//! abandoning against the k-th best D_A so far. A checkpoint whose lower
//! bound exceeds it cannot enter the top-k, so the top-k equals brute force
//! over the same shortlist.
//!
//! # Data flow (one file per stage)
//! ```text
//!  frame + ViewGeometry
//!        │ query.rs       resampled to the base's size (resample.rs);
//!        │                C_s (N×N), features, DTW envelopes, the fine
//!        ▼                working area, the coarse window
//!      Query ───────────────────────────────────────────────┐
//!        │ coarse.rs      stage 1: coarse AM at every       │ ncc.rs
//!        │                coarse offset (N/2)               │ NCC baseline:
//!        │ guide.rs       shortlist of the S best; hill     │ zero-mean NCC
//!        ▼                climb at full resolution          │ by FFT, every
//!   [Guided]  (index, guide offset, AM)                     │ reference
//!        │ recognizer.rs  all methods on the 3×3 windows:   │
//!        │ prune.rs       D_k, D_A (eq. 5), top-k,          │
//!        ▼                P* (eq. 7), κ                     │
//!   Recognition                                             │
//!        │ refine.rs      ZNCC at the base GSD around       │
//!        ▼                the guide offset, sub-pixel       ▼
//!       Fix ◀───────────────────────────────────────────────┘
//!        │ sequential.rs  Localizer (§3.6): gate by route
//!        ▼                order and predicted position
//!   the next frame's candidates
//! ```
//!
//! The window dot products of stage 1, the guide and the metric fix live
//! in `fixed.rs` (16-bit fixed point) and `kernels.rs` (f32).

mod coarse;
mod fixed;
mod guide;
mod kernels;
mod ncc;
pub mod pose;
mod prune;
mod query;
mod recognizer;
mod refine;
mod resample;
mod sequential;

use std::sync::OnceLock;

use rustfft::num_complex::Complex;

use crate::imagery::{GrayImage, PoseHypothesis, QueryPatch, Representation, ViewGeometry};
use crate::io::base::ReferenceBase;
use crate::method::{Member, Methods, PerMember};
use coarse::CoarseLevel;

pub use pose::{
    DEFAULT_ALTITUDE_SIGMA, DEFAULT_HEADING_SIGMA_DEG, MAX_ALTITUDE_SIGMA, MAX_HEADING_SIGMA_DEG,
    PoseUncertainty,
};
pub use prune::LEAD_WEIGHT;
pub use recognizer::{Consistency, reliability};
pub use resample::resize_bilinear;
pub use sequential::{Direction, Localizer, LocalizerOptions};

/// Default reliability threshold: a fix with κ below it is reported as
/// rejected. 0.15 keeps false fixes of the Atlanta evaluation at 0.1–0.5 %
/// (0.6–1.2 % at 0.1) with every positive still accepted, and costs the
/// closed loop almost nothing (README, reference-base section).
pub const DEFAULT_MIN_RELIABILITY: f64 = 0.15;

/// A shortlisted checkpoint: (index, (guide offset, guide AM), index of its
/// pose hypothesis in the query's lattice).
type Guided = (usize, ((i32, i32), f64), usize);

/// Where the weights w_k of eq. (5) come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Weighting {
    /// The base's global adequacy profile.
    #[default]
    Global,
    /// Each checkpoint's own profile (adaptation to the local landscape).
    PerCheckpoint,
}

/// Default [`SearchOptions::shortlist`], chosen by the measured accuracy
/// of `terranav eval` on Atlanta (README, "Reference base").
pub const DEFAULT_SHORTLIST: usize = 16;

/// Options of one search.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchOptions {
    /// Side of the coarse offset grid of the one-stage guide (≥ 2; used
    /// when [`SearchOptions::shortlist`] is 0).
    pub coarse_steps: usize,
    /// How many candidates to report (≥ 2, so κ is defined).
    pub top_k: usize,
    /// Fixes with κ below this (or the invariant member's κ below it,
    /// [`Fix::acceptance_reliability`]) are reported as rejected.
    pub min_reliability: f64,
    /// Lower bounds and early abandoning (exact); `false` is brute force.
    pub pruning: bool,
    /// Global or per-checkpoint weights.
    pub weighting: Weighting,
    /// Run the guide search over checkpoints in parallel (rayon).
    pub parallel: bool,
    /// Weights overriding the base's profiles (e.g. one member alone).
    pub weights: Option<PerMember<f64>>,
    /// Shortlist size S of the two-stage search: stage 1 ranks every
    /// candidate by the guide AM on the coarse pyramid level (N/2), and only
    /// the S best get the full-resolution guide, the window features and
    /// D_A. 0 = no coarse stage (full-resolution guide for every candidate,
    /// the one-stage estimator).
    pub shortlist: usize,
    /// Uncertainty of the frames' heading and altitude that
    /// [`Recognizer::query`] searches over (±3σ; [`pose`]).
    pub pose: PoseUncertainty,
}

impl Default for SearchOptions {
    fn default() -> Self {
        SearchOptions {
            coarse_steps: 5,
            top_k: 5,
            min_reliability: DEFAULT_MIN_RELIABILITY,
            pruning: true,
            weighting: Weighting::Global,
            parallel: false,
            weights: None,
            shortlist: DEFAULT_SHORTLIST,
            pose: PoseUncertainty::default(),
        }
    }
}

/// A prepared query: its N×N structural image under each pose hypothesis
/// (with the features of every base method), and its working area at the
/// fine sampling for the metric offset.
#[derive(Clone, Debug)]
pub struct Query {
    /// C_s of the query under the reported pose (N×N, z-scored).
    pub structural: GrayImage,
    /// Working area under the reported pose at the fine sampling
    /// ([`Query::fine`]): made with the query without pose search (its fix
    /// always uses it), on first use with it (a fix under another
    /// hypothesis corrects the frame again instead).
    fine: OnceLock<GrayImage>,
    /// The frame's size when it had to be resampled to the base's.
    pub resampled_from: Option<(usize, usize)>,
    /// The pose hypotheses searched.
    lattice: pose::Lattice,
    /// The query under each hypothesis (made on first use; `None`: flat).
    hyps: Vec<OnceLock<Option<pose::Hyp>>>,
    /// The patch, frame and view the hypotheses come from (none for a
    /// query made from a structural image or without pose search).
    source: Option<QuerySource>,
}

/// What a query's hypotheses are made from.
#[derive(Clone, Debug)]
struct QuerySource {
    patch: QueryPatch,
    frame: GrayImage,
    view: ViewGeometry,
}

/// A checkpoint's distances to a query.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckpointDistances {
    /// Index in the base.
    pub index: usize,
    /// D_k per member (NaN for members not in the base; ∞ when pruned).
    pub distances: PerMember<f64>,
    /// Guide's best offset, structural pixels (x right, y down).
    pub offset_px: (i32, i32),
    /// The pose hypothesis the distances are under.
    pub pose: PoseHypothesis,
}

/// One candidate of the top-k.
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// Index in the base.
    pub index: usize,
    /// Sequence number of the checkpoint.
    pub seq: usize,
    /// D_A (eq. 5).
    pub d_a: f64,
    /// Guide offset, structural pixels.
    pub offset_px: (i32, i32),
    /// The pose hypothesis of its best match.
    pub pose: PoseHypothesis,
    /// Each member's D_k at that offset and pose (the minimum over the
    /// nine windows, FT's at the offset itself); NaN for a member the
    /// search did not compare (one of zero weight).
    pub distances: PerMember<f64>,
}

/// Counters of a search.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SearchStats {
    /// Checkpoints considered.
    pub checkpoints: usize,
    /// Checkpoints kept by stage 1 for the full search (the shortlist).
    pub shortlisted: usize,
    /// Checkpoints pruned by a lower bound before any DTW.
    pub pruned: usize,
    /// DTW/DDTW window evaluations abandoned early.
    pub abandoned: usize,
    /// DTW/DDTW window evaluations run.
    pub dtw_evaluations: usize,
}

/// The result of recognising one query.
#[derive(Clone, Debug, PartialEq)]
pub struct Recognition {
    /// Best candidates, by increasing D_A (ties by index).
    pub candidates: Vec<Candidate>,
    /// κ = (D_(2) − D_(1)) / D_(2) in [0, 1] (0 with one candidate).
    pub reliability: f64,
    /// Search counters.
    pub stats: SearchStats,
    /// The appearance-invariant member's own ranking of the whole
    /// shortlist ([`Invariant`]); `None` on a base without AM on
    /// orientation (or where it has zero weight).
    pub invariant: Option<Invariant>,
}

/// AM on the orientation representation (`AM-O`), the member that survives
/// a change of appearance best (docs/recognition.md, "Pose error and
/// appearance change"): its first over the whole shortlist and its κ there.
/// The consistency check asks it to agree with P*, and names its first as
/// P* when it does not ([`Recognizer::consistency`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Invariant {
    /// Its first: index, offset and pose, its distances so far (D_A is
    /// infinite where the search pruned the candidate before finishing).
    pub candidate: Candidate,
    /// Its D_k / s_k there.
    pub distance: f64,
    /// κ of its ranking: (d_(2) − d_(1)) / d_(2).
    pub reliability: f64,
}

/// The member [`Invariant`] is about.
pub const INVARIANT_MEMBER: Member = Member {
    method: crate::method::Method::Amplitude,
    representation: Representation::Orientation,
};

/// A position fix.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Fix {
    /// Whether the members of each representation, alone, also rank P*
    /// first among the top candidates ([`Recognizer::locate`]'s consistency
    /// check): a fix whose representations disagree is not accepted,
    /// whatever κ (the brightness and the structure of the frame point at
    /// different places: a change of appearance the weights did not
    /// foresee), and its P* is then the appearance-invariant member's first
    /// ([`Recognizer::consistency`]). True for single methods and NCC.
    pub consistent: bool,
    /// Index of P* in the base.
    pub index: usize,
    /// Sequence number of P*.
    pub seq: usize,
    /// Fix, local metres east.
    pub x_m: f64,
    /// Fix, local metres north.
    pub y_m: f64,
    /// Offset of the frame centre from P*, metres (east, north).
    pub offset_m: (f64, f64),
    /// κ.
    pub reliability: f64,
    /// κ of the appearance-invariant member's own ranking
    /// ([`Invariant::reliability`]) where the base has that member; `None`
    /// for single methods, NCC and bases without it.
    pub invariant_reliability: Option<f64>,
    /// κ of the orientation members' own ranking of the top candidates
    /// (the mean of their D_k / s_k, as the consistency check ranks them)
    /// for a consistent fix on a base with both representations; `None`
    /// otherwise. Reported, not used for acceptance: off-route frames the
    /// ensemble accepts under a change of band have it low
    /// (docs/recognition.md, "Off-route frames, and on maps the route
    /// covers").
    pub orientation_reliability: Option<f64>,
    /// Consistent, and κ and the invariant member's κ both ≥ the
    /// threshold ([`Fix::acceptance_reliability`]).
    pub accepted: bool,
    /// D_A of P* (or 1 − ρ for NCC; for an inconsistent fix, the
    /// appearance-invariant member's D_k / s_k).
    pub score: f64,
    /// Heading correction found by the pose search (docs/design.md §10):
    /// the true heading is the reported one plus this, degrees; 0 when the
    /// search assumed the reported heading.
    pub heading_correction_deg: f64,
    /// Standard deviation of [`Fix::heading_correction_deg`], degrees;
    /// `None` when the heading was not estimated.
    pub heading_sigma_deg: Option<f64>,
    /// Altitude (scale) correction: the true altitude above ground is the
    /// reported one times this; 1 when the search assumed the reported
    /// altitude.
    pub scale_correction: f64,
    /// Standard deviation of [`Fix::scale_correction`]; `None` when the
    /// scale was not estimated.
    pub scale_sigma: Option<f64>,
}

impl Fix {
    /// The κ the threshold is applied to: `None` for an inconsistent fix
    /// (never accepted); else the smaller of κ and the invariant member's
    /// κ. The members may agree on a wrong checkpoint whose margin only the
    /// ensemble sees: panchromatic Rotterdam frames against its
    /// near-infrared band accepted 4 wrong fixes of 420 at κ 0.15–0.21
    /// with the ensemble's κ alone, none of 407 with both
    /// (docs/recognition.md, "Panchromatic frames against a multispectral
    /// base").
    pub fn acceptance_reliability(&self) -> Option<f64> {
        self.consistent.then(|| match self.invariant_reliability {
            Some(k) => self.reliability.min(k),
            None => self.reliability,
        })
    }
}

/// Recognises frames against a base.
pub struct Recognizer {
    base: ReferenceBase,
    methods: Methods,
    /// The base's members, in [`crate::io::base::BaseParams::members`]
    /// order.
    members: Vec<Member>,
    /// Normalised weights, per checkpoint (global copies when global).
    weights: Vec<PerMember<f64>>,
    /// The representation the guide (offset and pose search) works on: the
    /// one whose members carry the larger share of the global weights.
    guide: Representation,
    options: SearchOptions,
    ncc_spectra: OnceLock<Vec<Vec<Complex<f64>>>>,
    coarse: CoarseLevel,
    /// The full-resolution level of the guide.
    full: CoarseLevel,
    /// The level of stage 0 (f = 4), for bases of more than
    /// [`STAGE0_MIN_CHECKPOINTS`] candidates.
    tiny: Option<CoarseLevel>,
}

/// Above this many candidates, stage 0 ranks them on the f = 4 level (8×8
/// windows at N = 32, 25 offsets) and keeps the best
/// max([`STAGE0_MIN_KEPT`], candidates / [`STAGE0_KEEP_DIVISOR`]) for stage 1:
/// the search of a 10,000-checkpoint base without scanning every one at
/// f = 2. Below it (every base of the DEV maps), no stage 0.
pub const STAGE0_MIN_CHECKPOINTS: usize = 256;
/// Fewest candidates stage 0 keeps.
pub const STAGE0_MIN_KEPT: usize = 64;
/// Stage 0 keeps at least 1/this of the candidates.
pub const STAGE0_KEEP_DIVISOR: usize = 16;
