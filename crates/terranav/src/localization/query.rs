//! Query preparation: a camera frame (resampled to the base's frame size
//! when it differs) → its working area at the fine sampling for the metric
//! offset, and the N×N structural image C_s of each pose hypothesis (the
//! reported pose's made at once, the others sampled from the patch on
//! first use) with its coarse window, features and DTW envelopes (paper
//! §3.2, §3.5; docs/design.md §10).

use std::sync::OnceLock;

use super::coarse::LevelQuery;
use super::pose::{Hyp, Lattice, PoseUncertainty, Prepared};
use super::resample::resize_bilinear;
use super::{Query, QuerySource, Recognizer};
use crate::error::{Error, Result};
use crate::imagery::{
    GrayImage, PoseHypothesis, QueryPatch, Representation, ViewGeometry, orientation_image,
    structural_image, window_channels,
};
use crate::method::dtw::{Envelope, envelope};
use crate::method::{Features, Method};
use crate::pipeline::SignalConfig;
use crate::signal::{Linearization, Signal};

impl Recognizer {
    /// Prepares a query from a camera frame and its view with the pose
    /// uncertainty of the search options ([`super::SearchOptions::pose`]).
    ///
    /// # Errors
    /// As [`Recognizer::query_with_pose`].
    pub fn query(&self, frame: &GrayImage, view: &ViewGeometry) -> Result<Query> {
        self.query_with_pose(frame, view, &self.options.pose)
    }

    /// Prepares a query from a camera frame, its view and the uncertainty
    /// of that view's heading and altitude: the frame is resampled to the
    /// base's frame size when it differs (noted in
    /// [`Query::resampled_from`]), then corrected as the references were.
    /// With a non-zero uncertainty the search covers ±3σ of it
    /// ([`super::pose`]).
    ///
    /// # Errors
    /// Those of [`structural_image`] ([`Error::FlatTerrain`] for a
    /// featureless frame, [`Error::WorkingAreaOutsideFrame`], …) and of
    /// [`PoseUncertainty::validate`].
    pub fn query_with_pose(
        &self,
        frame: &GrayImage,
        view: &ViewGeometry,
        pose: &PoseUncertainty,
    ) -> Result<Query> {
        pose.validate()?;
        let p = &self.base.params;
        let (w, h) = (p.frame_width_px, p.frame_height_px);
        let (frame, resampled_from) = if frame.width() != w || frame.height() != h {
            (
                resize_bilinear(frame, w, h)?,
                Some((frame.width(), frame.height())),
            )
        } else {
            (frame.clone(), None)
        };
        let view = ViewGeometry {
            hfov_deg: p.hfov_deg,
            ..*view
        };
        let lattice = Lattice::new(pose);
        let mut q = if lattice.len() == 1 {
            let fine = structural_image(&frame, &self.fine_config(), Some(&view))?;
            let b = structural_image(&frame, &p.signal, Some(&view))?;
            let o = if p.uses_orientation() {
                let twice = SignalConfig {
                    size: 2 * p.window_px(),
                    ..p.signal.clone()
                };
                let o = orientation_image(&structural_image(&frame, &twice, Some(&view))?)?;
                Some(
                    window_channels(&o, 3, 0, 0, p.window_px())
                        .ok_or(Error::FlatTerrain { std_dev: 0.0 })?,
                )
            } else {
                None
            };
            let q = self.query_with_lattice(b, o, lattice)?;
            let _ = q.fine.set(fine);
            q
        } else {
            let patch = QueryPatch::new(&frame, &p.signal.imagery(), &view)?;
            let id = lattice.hypothesis(lattice.identity());
            let b = patch.brightness(id)?;
            let o = if p.uses_orientation() {
                Some(patch.orientation(id)?)
            } else {
                None
            };
            let mut q = self.query_with_lattice(b, o, lattice)?;
            q.source = Some(QuerySource { patch, frame, view });
            q
        };
        q.resampled_from = resampled_from;
        Ok(q)
    }

    /// The query's working area under the reported pose at the fine
    /// sampling ([`crate::io::base::BaseParams::fine_working_px`] square,
    /// z-scored): made with a query without pose search, else from its
    /// frame on first use.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a query made from a structural
    /// image alone; those of [`structural_image`].
    pub fn query_fine<'q>(&self, q: &'q Query) -> Result<&'q GrayImage> {
        if let Some(f) = q.fine.get() {
            return Ok(f);
        }
        let src = q.source.as_ref().ok_or_else(|| {
            Error::invalid(
                "query",
                "structural only",
                "the fine working area needs a frame",
            )
        })?;
        let fine = structural_image(&src.frame, &self.fine_config(), Some(&src.view))?;
        Ok(q.fine.get_or_init(|| fine))
    }

    /// The pipeline of the fine working area: the base's, at
    /// [`crate::io::base::BaseParams::fine_working_px`].
    pub(super) fn fine_config(&self) -> SignalConfig {
        SignalConfig {
            size: self.base.params.fine_working_px(),
            ..self.base.params.signal.clone()
        }
    }

    /// A query from an N×N brightness structural image (signals already
    /// made): the reported pose only, no fine working area, brightness
    /// members only (on a base that uses orientation, its members get no
    /// distance; the guide needs brightness).
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] for another size than N×N.
    pub fn query_from_structural(&self, structural: GrayImage) -> Result<Query> {
        self.query_with_lattice(structural, None, Lattice::identity_only())
    }

    fn query_with_lattice(
        &self,
        structural: GrayImage,
        orientation: Option<GrayImage>,
        lattice: Lattice,
    ) -> Result<Query> {
        let n = self.base.params.window_px();
        if structural.width() != n || structural.height() != n {
            return Err(Error::LengthMismatch {
                reference: n * n,
                observed: structural.width() * structural.height(),
            });
        }
        let hyps: Vec<OnceLock<Option<Hyp>>> =
            (0..lattice.len()).map(|_| OnceLock::new()).collect();
        let id = lattice.hypothesis(lattice.identity());
        let _ = hyps[lattice.identity()].set(self.make_hyp(
            id,
            Some(structural.clone()),
            Some(orientation),
        ));
        Ok(Query {
            structural,
            fine: OnceLock::new(),
            resampled_from: None,
            lattice,
            hyps,
            source: None,
        })
    }

    /// [`Recognizer::query_from_structural`]'s query with its fine working
    /// area `fine` (cut from a reference as the structural image was: for
    /// the metric fix and NCC).
    pub fn query_from_structural_and_fine(
        &self,
        structural: GrayImage,
        fine: GrayImage,
    ) -> Result<Query> {
        let q = self.query_from_structural(structural)?;
        let _ = q.fine.set(fine);
        Ok(q)
    }

    /// The query under hypothesis `h` (made on first use; `None` when its
    /// structural image is flat).
    pub(super) fn hyp<'q>(&self, q: &'q Query, h: usize) -> Option<&'q Hyp> {
        q.hyps[h]
            .get_or_init(|| {
                let source = q.source.as_ref()?;
                self.hyp_from_patch(&source.patch, q.lattice.hypothesis(h))
            })
            .as_ref()
    }

    /// The query under `pose`, sampled from `patch` (`None` when flat):
    /// the guide's representation now, the other on first use
    /// ([`Recognizer::prepared`]) — most hypotheses never reach the
    /// members.
    pub(super) fn hyp_from_patch(&self, patch: &QueryPatch, pose: PoseHypothesis) -> Option<Hyp> {
        match self.guide {
            Representation::Brightness => self.make_hyp(pose, patch.brightness(pose).ok(), None),
            Representation::Orientation => {
                self.make_hyp(pose, None, Some(patch.orientation(pose).ok()))
            }
        }
    }

    /// The query under `pose` from its structural images (`None` when the
    /// guide's representation is missing): `brightness` made (`Some`, the
    /// image or `None` when flat) or not, `orientation` made (`Some`) or
    /// left to be made from the patch.
    pub(super) fn make_hyp(
        &self,
        pose: PoseHypothesis,
        brightness: Option<GrayImage>,
        orientation: Option<Option<GrayImage>>,
    ) -> Option<Hyp> {
        let structural = match self.guide {
            Representation::Brightness => brightness.clone()?,
            Representation::Orientation => orientation.clone().flatten()?,
        };
        let made_b = OnceLock::new();
        if brightness.is_some() || self.guide == Representation::Brightness {
            let _ = made_b.set(brightness);
        }
        let made_o = OnceLock::new();
        if let Some(o) = orientation {
            let _ = made_o.set(o);
        } else if !self.base.params.uses_orientation() {
            let _ = made_o.set(None);
        }
        let sums = sum_and_squares(structural.pixels());
        Some(Hyp {
            structural,
            sums,
            full: OnceLock::new(),
            coarse: OnceLock::new(),
            tiny: OnceLock::new(),
            pose,
            brightness: made_b,
            orientation: made_o,
            prepared: OnceLock::new(),
        })
    }

    /// `hyp`'s structural image on the full-resolution level (its values
    /// and sums as they are, in that level's fixed point).
    pub(super) fn full_window<'h>(&self, hyp: &'h Hyp) -> &'h LevelQuery {
        hyp.full
            .get_or_init(|| self.full.query_as_is(hyp.structural.pixels(), hyp.sums))
    }

    /// Stage 1's window of `hyp` (f = 2).
    pub(super) fn coarse_window<'h>(&self, hyp: &'h Hyp) -> &'h LevelQuery {
        hyp.coarse
            .get_or_init(|| self.coarse.query(&hyp.structural))
    }

    /// Stage 0's window of `hyp` (f = 4), when the recognizer has that
    /// level.
    pub(super) fn tiny_window<'h>(&self, hyp: &'h Hyp) -> Option<&'h LevelQuery> {
        hyp.tiny
            .get_or_init(|| self.tiny.as_ref().map(|t| t.query(&hyp.structural)))
            .as_ref()
    }

    /// The features and DTW envelopes of every member for `hyp` (`None`
    /// when a representation they need is missing), its representations not
    /// made yet sampled from `patch` under its pose.
    pub(super) fn prepared<'h>(
        &self,
        patch: Option<&QueryPatch>,
        hyp: &'h Hyp,
    ) -> Option<&'h Prepared> {
        hyp.prepared
            .get_or_init(|| {
                let b = hyp
                    .brightness
                    .get_or_init(|| patch.and_then(|p| p.brightness(hyp.pose).ok()));
                let o = hyp
                    .orientation
                    .get_or_init(|| patch.and_then(|p| p.orientation(hyp.pose).ok()));
                let features = self.features(b.as_ref(), o.as_ref())?;
                let envelopes = self
                    .members
                    .iter()
                    .zip(&features)
                    .map(|(&m, f)| self.envelope(m.method, f))
                    .collect();
                Some((features, envelopes))
            })
            .as_ref()
    }

    fn envelope(&self, m: Method, f: &Features) -> Option<Envelope> {
        let band = self.base.params.method_config.dtw_band_fraction;
        match m {
            Method::Dtw | Method::Ddtw => {
                let dtw = crate::method::Dtw::new(band);
                let n = f.as_slice().len();
                Some(envelope(f.as_slice(), dtw.radius(n, n)))
            }
            _ => None,
        }
    }

    /// Every member's prepared features of the structural images
    /// `brightness` (N×N) and `orientation` (N × 3N); `None` when a member
    /// needs one that is missing.
    pub(super) fn features(
        &self,
        brightness: Option<&GrayImage>,
        orientation: Option<&GrayImage>,
    ) -> Option<Vec<Features>> {
        self.features_of(brightness, orientation, |_| true)
    }

    /// [`Recognizer::features`] of the members `used(index)` selects; the
    /// others get empty features (never compared). `None` when a selected
    /// member's image is missing (the others' may be).
    pub(super) fn features_of(
        &self,
        brightness: Option<&GrayImage>,
        orientation: Option<&GrayImage>,
        used: impl Fn(usize) -> bool,
    ) -> Option<Vec<Features>> {
        let p = &self.base.params;
        let images: Vec<Option<&GrayImage>> = self
            .members
            .iter()
            .map(|m| match m.representation {
                Representation::Brightness => brightness,
                Representation::Orientation => orientation,
            })
            .collect();
        let key = |mi: usize| {
            let m = self.members[mi];
            (m.representation, *p.signal.linearization.get(m.method))
        };
        // Members reading the same image the same way share its signal; a
        // method whose features are the samples (AM) takes the signal when
        // no other member needs it any more, so those come last.
        let mut order: Vec<usize> = (0..self.members.len()).filter(|&mi| used(mi)).collect();
        if order.iter().any(|&mi| images[mi].is_none()) {
            return None;
        }
        order.sort_by_key(|&mi| self.members[mi].method == Method::Amplitude);
        let mut signals: Vec<((Representation, Linearization), Option<Signal>)> = Vec::new();
        let mut out: Vec<Features> = (0..self.members.len())
            .map(|_| Features(Vec::new()))
            .collect();
        for (k, &mi) in order.iter().enumerate() {
            let (rep, op) = key(mi);
            let at = match signals.iter().position(|(kk, _)| *kk == (rep, op)) {
                Some(i) => i,
                None => {
                    signals.push(((rep, op), None));
                    signals.len() - 1
                }
            };
            let signal = match signals[at].1.take() {
                Some(s) => s,
                None => Signal::linearize_channels(images[mi]?, rep.channels(), op),
            };
            let method = self.methods.get(self.members[mi].method);
            out[mi] = if order[k + 1..].iter().any(|&mj| key(mj) == (rep, op)) {
                let f = method.prepare(&signal);
                signals[at].1 = Some(signal);
                f
            } else {
                method.prepare_owned(signal)
            };
        }
        Some(out)
    }
}

/// Σv and Σv² of `px`, in f64 ([`crate::imagery::lane_sum`]).
pub(super) fn sum_and_squares(px: &[f32]) -> (f64, f64) {
    (
        crate::imagery::lane_sum(px, f64::from),
        crate::imagery::lane_sum(px, |v| f64::from(v) * f64::from(v)),
    )
}
