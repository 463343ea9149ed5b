//! Adequacy of recognition methods: criteria C1–C5, integral score Φ_k,
//! selection M* and weights w_k (paper §3.4–3.5, eq. 3–6).
//!
//! Before recognising, measure how each method behaves on artificial families
//! Ω_h of the observed landscape ([`crate::family`]), then select or weight
//! the methods by that adequacy:
//!
//! 1. For each step h (the paper: d1 = 2, d2 = 4 pixels) a family of 2n + 1
//!    members gives each method k a distance sequence
//!    D_k(S_0, S_j), j = −n..n ([`DistanceSequence`]).
//! 2. From it, C1 uniformity, C2 symmetry, C3 convergence rate
//!    ([`ShiftCriteria`]; the paper's Tables 1–2); from two steps d1 < d2 the
//!    sensitivity coefficients u_1..u_3, u_k ([`Sensitivity`], Table 3) and
//!    C4 = 1/u_k; the per-criterion shares of u ([`sensitivity_weights`],
//!    Table 4).
//! 3. The project's C5 discrimination ([`discrimination`]): the fraction of
//!    perturbed members of the base that the method does **not** identify
//!    as their own base among several candidate places.
//! 4. Normalisation across the compared methods ([`CriterionNormalization`]),
//!    Φ_k = Σ α_i Ĉ_ik (eq. 3, [`Alpha`]), M* = argmin Φ_k (eq. 4), and
//!    w_k = (Φ_k + ε)^-1 / Σ_r (Φ_r + ε)^-1 (eq. 6).
//!
//! Every criterion here is **lower is better**, as eq. (4) requires of Φ.
//! The paper's Table 4 reads its u coefficients the other way (a larger u,
//! a larger weight); [`paper`] reproduces that arithmetic exactly, and shows
//! that read lower-is-better its Tables 1–2 favour FT, while its text prefers
//! WT from Table 4. The code does not tune anything to hide the difference.
//!
//! What gets computed is kept in an [`AdequacyProfile`] (serde), which gives
//! the ensemble of eq. (5) ([`AdequacyProfile::ensemble`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::family::{self, FamilyKind, Perturbation, Windows};
use crate::imagery::{GrayImage, Representation};
use crate::method::{Features, Member, Method, Methods, PerMember};
use crate::pipeline::SignalConfig;
use crate::recognition::{DistanceScales, Ensemble, prepare_image};

pub mod criteria;
pub mod evaluation;
pub mod paper;
pub mod score;

pub use criteria::{
    DistanceSequence, EPSILON_0, Sensitivity, ShiftCriteria, convergence_rate, sensitivity_weights,
    symmetry, uniformity,
};
pub use score::{
    Alpha, CRITERIA, CriterionNormalization, integral_scores, normalize, select, weights,
};

/// Default ε of eq. (6).
pub const DEFAULT_EPSILON: f64 = 1e-9;

/// Everything an assessment needs besides the image and the pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdequacyConfig {
    /// Steps h of the families, strictly increasing (the paper: 2 and 4
    /// pixels). With two or more, C4 comes from the first and the last.
    pub steps: Vec<f64>,
    /// Members on each side, n ≥ 1.
    pub n: usize,
    /// The transformation of the families (default: shift along x, crop).
    pub kind: FamilyKind,
    /// The methods compared, each once.
    pub methods: Vec<Method>,
    /// The representations each method runs on (default: brightness, the
    /// paper's); the members compared are methods × representations.
    pub representations: Vec<Representation>,
    /// The methods that also run on orientation (those of `methods` among
    /// them; default: all).
    pub orientation_methods: Vec<Method>,
    /// α of eq. (3).
    pub alpha: Alpha,
    /// How criteria are normalised across methods.
    pub normalization: CriterionNormalization,
    /// ε of eq. (6), > 0.
    pub epsilon: f64,
    /// Whether to measure C5 discrimination (needs decoy places: windows of
    /// the base at ± the margin).
    pub discrimination: bool,
    /// Margin of the windows for non-shift families, pixels (shift families
    /// use n·h_max). `None`: an eighth of the base's shorter side.
    pub margin_px: Option<usize>,
    /// Seed of every random perturbation.
    pub seed: u64,
}

impl Default for AdequacyConfig {
    fn default() -> Self {
        AdequacyConfig {
            steps: vec![2.0, 4.0],
            n: 5,
            kind: FamilyKind::default(),
            methods: Method::ALL.to_vec(),
            representations: vec![Representation::Brightness],
            orientation_methods: Method::ALL.to_vec(),
            alpha: Alpha::default(),
            normalization: CriterionNormalization::Sum,
            epsilon: DEFAULT_EPSILON,
            discrimination: true,
            margin_px: None,
            seed: 1,
        }
    }
}

impl AdequacyConfig {
    /// The members compared ([`Member::select`]).
    pub fn members(&self) -> Vec<Member> {
        Member::select(
            &self.methods,
            &self.orientation_methods,
            &self.representations,
        )
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field: steps empty, not
    /// positive, or not strictly increasing; n = 0; no methods; ε ≤ 0; α
    /// weighting C4 with one step or C5 when it is switched off;
    /// [`Error::CircularShiftFamily`] for a circular shift;
    /// [`Error::DuplicateMethod`] for a method listed twice.
    pub fn validate(&self) -> Result<()> {
        let steps_text = || {
            self.steps
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        if self.steps.is_empty() {
            return Err(Error::invalid("steps", "", "give at least one step"));
        }
        if self.steps.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(Error::invalid(
                "steps",
                steps_text(),
                "every step must be > 0",
            ));
        }
        if self.steps.windows(2).any(|w| w[1] <= w[0]) {
            return Err(Error::invalid(
                "steps",
                steps_text(),
                "steps must be strictly increasing (d1 < d2 < …)",
            ));
        }
        if self.n == 0 {
            return Err(Error::invalid(
                "n",
                0,
                "a family needs at least one member on each side (n ≥ 1)",
            ));
        }
        if self.methods.is_empty() {
            return Err(Error::invalid("methods", "", "name at least one method"));
        }
        for (i, m) in self.methods.iter().enumerate() {
            if self.methods[..i].contains(m) {
                return Err(Error::DuplicateMethod {
                    name: m.code().to_string(),
                });
            }
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(Error::invalid(
                "epsilon",
                self.epsilon,
                "must be finite and > 0",
            ));
        }
        if let FamilyKind::Shift {
            mode: family::ShiftMode::Circular,
            ..
        } = self.kind
        {
            return Err(Error::CircularShiftFamily);
        }
        let a = self.alpha.values();
        if a[3] > 0.0 && self.steps.len() < 2 {
            return Err(Error::invalid(
                "alpha",
                self.alpha,
                "α_4 > 0 but C4 sensitivity needs two steps d1 < d2",
            ));
        }
        if a[4] > 0.0 && !self.discrimination {
            return Err(Error::invalid(
                "alpha",
                self.alpha,
                "α_5 > 0 but C5 discrimination is switched off",
            ));
        }
        Ok(())
    }

    fn windows(&self, base: &GrayImage) -> Result<Windows> {
        match self.kind {
            FamilyKind::Shift { .. } => {
                let max = self.steps.last().copied().unwrap_or(1.0);
                if max.fract() != 0.0 || self.steps.iter().any(|s| s.fract() != 0.0) {
                    return Err(Error::invalid(
                        "steps",
                        max,
                        "shift steps must be whole numbers of pixels",
                    ));
                }
                Windows::for_base(base, self.n, max as usize)
            }
            _ => {
                let m = self
                    .margin_px
                    .unwrap_or(base.width().min(base.height()) / 8)
                    .max(1);
                Windows::for_base(base, 1, m)
            }
        }
    }
}

/// One method on one family.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// The step h.
    pub step: f64,
    /// D(S_0, S_j), j = −n..n.
    pub distances: DistanceSequence,
    /// C1–C3 of that sequence.
    pub criteria: ShiftCriteria,
}

/// Everything measured and scored for one method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodAdequacy {
    /// Which member (method and representation).
    pub member: Member,
    /// One result per step, in step order.
    pub steps: Vec<StepResult>,
    /// u_1..u_3, u_k between the first and the last step (≥ 2 steps).
    pub sensitivity: Option<Sensitivity>,
    /// The paper's Table 4 column for this method: u_i / Σ_r u_i (C1..C4).
    pub sensitivity_weights: Option<[f64; 4]>,
    /// C5 discrimination, [0, 1], lower is better (when measured).
    pub discrimination: Option<f64>,
    /// The criteria entering eq. (3): C1–C3 averaged over the steps, C4 =
    /// 1/u_k, C5. `None` where not measured.
    pub criteria: [Option<f64>; CRITERIA],
    /// The criteria normalised across the methods.
    pub normalized: [f64; CRITERIA],
    /// Φ_k (eq. 3), lower is better.
    pub phi: f64,
    /// w_k (eq. 6).
    pub weight: f64,
    /// s_k: the median of the method's family distances, the scale of D̃_k
    /// in eq. (5).
    pub scale: f64,
}

/// The adequacy of the compared methods for one base image (one landscape):
/// every number computed, the selection M* and the weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdequacyProfile {
    /// The family transformation.
    pub kind: FamilyKind,
    /// Members on each side.
    pub n: usize,
    /// The window geometry of the members (absent for profiles made from
    /// numbers alone).
    pub windows: Option<Windows>,
    /// α of eq. (3).
    pub alpha: Alpha,
    /// Criterion normalisation.
    pub normalization: CriterionNormalization,
    /// ε of eq. (6).
    pub epsilon: f64,
    /// Per member, in the order compared.
    pub rows: Vec<MethodAdequacy>,
    /// M* = argmin Φ_k (eq. 4).
    pub selected: Member,
}

/// The distances of one method's family, as measured: one sequence per step.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurements {
    /// The member.
    pub member: Member,
    /// (step, sequence) in increasing step order.
    pub sequences: Vec<(f64, DistanceSequence)>,
    /// C5, if measured.
    pub discrimination: Option<f64>,
}

impl AdequacyProfile {
    /// Scores measured distance sequences: C1–C3 per step, u and C4 between
    /// the first and last step, then eq. (3), (4), (6).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for no methods or steps that differ
    /// between methods, [`Error::DuplicateMethod`], the errors of
    /// [`ShiftCriteria::of`] (e.g. [`Error::DegenerateFamily`], naming the
    /// method and step), of [`integral_scores`] and of [`weights`].
    pub fn from_measurements(
        measurements: Vec<Measurements>,
        kind: FamilyKind,
        alpha: Alpha,
        normalization: CriterionNormalization,
        epsilon: f64,
    ) -> Result<Self> {
        let Some(first) = measurements.first() else {
            return Err(Error::invalid("methods", "", "name at least one method"));
        };
        let steps: Vec<f64> = first.sequences.iter().map(|(s, _)| *s).collect();
        if steps.is_empty() {
            return Err(Error::invalid("steps", "", "give at least one step"));
        }
        let n = first.sequences[0].1.n();
        let mut rows = Vec::with_capacity(measurements.len());
        for (i, m) in measurements.iter().enumerate() {
            if measurements[..i].iter().any(|p| p.member == m.member) {
                return Err(Error::DuplicateMethod {
                    name: m.member.code(),
                });
            }
            let these: Vec<f64> = m.sequences.iter().map(|(s, _)| *s).collect();
            if these != steps {
                return Err(Error::invalid(
                    "steps",
                    format!("{these:?}"),
                    format!("every method must be measured at the same steps {steps:?}"),
                ));
            }
            let mut results = Vec::with_capacity(steps.len());
            for (step, seq) in &m.sequences {
                let criteria = ShiftCriteria::of(seq).map_err(|e| match e {
                    Error::DegenerateFamily { n, .. } => Error::DegenerateFamily {
                        context: format!(" ({}, step {step})", m.member.label()),
                        n,
                    },
                    other => other,
                })?;
                results.push(StepResult {
                    step: *step,
                    distances: seq.clone(),
                    criteria,
                });
            }
            let sensitivity = (results.len() >= 2).then(|| {
                Sensitivity::between(&results[0].criteria, &results[results.len() - 1].criteria)
            });
            let mean = |f: fn(&ShiftCriteria) -> f64| {
                results.iter().map(|r| f(&r.criteria)).sum::<f64>() / results.len() as f64
            };
            let criteria = [
                Some(mean(|c| c.c1)),
                Some(mean(|c| c.c2)),
                Some(mean(|c| c.c3)),
                sensitivity.map(|s| s.c4()),
                m.discrimination,
            ];
            let all: Vec<f64> = results
                .iter()
                .flat_map(|r| r.distances.right.iter().chain(&r.distances.left))
                .copied()
                .collect();
            let scale = crate::recognition::median(&all);
            rows.push(MethodAdequacy {
                member: m.member,
                steps: results,
                sensitivity,
                sensitivity_weights: None,
                discrimination: m.discrimination,
                criteria,
                normalized: [0.0; CRITERIA],
                phi: 0.0,
                weight: 0.0,
                scale: if scale > 0.0 { scale } else { 1.0 },
            });
        }
        let sens: Option<Vec<Sensitivity>> = rows.iter().map(|r| r.sensitivity).collect();
        if let Some(Ok(w)) = sens.map(|s| sensitivity_weights(&s)) {
            for (row, w) in rows.iter_mut().zip(w) {
                row.sensitivity_weights = Some(w);
            }
        }
        let mut profile = AdequacyProfile {
            kind,
            n,
            windows: None,
            alpha,
            normalization,
            epsilon,
            selected: rows[0].member,
            rows,
        };
        profile.rescore(alpha, normalization, epsilon)?;
        Ok(profile)
    }

    /// Recomputes normalisation, Φ_k, M* and w_k with other α,
    /// normalisation or ε (the criteria stay).
    ///
    /// # Errors
    /// Those of [`integral_scores`] and [`weights`].
    pub fn rescore(
        &mut self,
        alpha: Alpha,
        normalization: CriterionNormalization,
        epsilon: f64,
    ) -> Result<()> {
        let table: Vec<[Option<f64>; CRITERIA]> = self.rows.iter().map(|r| r.criteria).collect();
        let phi = integral_scores(&table, &alpha, normalization)?;
        let w = weights(&phi, epsilon)?;
        let normalized = normalize(&table, normalization);
        for (((row, p), w), c) in self.rows.iter_mut().zip(&phi).zip(&w).zip(normalized) {
            row.phi = *p;
            row.weight = *w;
            row.normalized = c;
        }
        self.selected = self.rows[select(&phi).unwrap_or(0)].member;
        self.alpha = alpha;
        self.normalization = normalization;
        self.epsilon = epsilon;
        Ok(())
    }

    /// Replaces C5 by `c5` (one value per row, in row order) and rescores
    /// with the profile's α, normalisation and ε. Used when the candidates
    /// of C5 are the other checkpoints of a reference base rather than decoy
    /// windows of the same image.
    ///
    /// # Errors
    /// [`Error::LengthMismatch`] when `c5` has not one value per method, and
    /// those of [`AdequacyProfile::rescore`].
    pub fn set_discrimination(&mut self, c5: &[f64]) -> Result<()> {
        if c5.len() != self.rows.len() {
            return Err(Error::LengthMismatch {
                reference: self.rows.len(),
                observed: c5.len(),
            });
        }
        for (row, &c) in self.rows.iter_mut().zip(c5) {
            row.discrimination = Some(c);
            row.criteria[4] = Some(c);
        }
        self.rescore(self.alpha, self.normalization, self.epsilon)
    }

    /// The members from best (lowest Φ) to worst.
    pub fn ranking(&self) -> Vec<Member> {
        let mut r: Vec<&MethodAdequacy> = self.rows.iter().collect();
        r.sort_by(|a, b| a.phi.total_cmp(&b.phi));
        r.into_iter().map(|m| m.member).collect()
    }

    /// The row of `member` (a method alone means it on brightness), if
    /// compared.
    pub fn row(&self, member: impl Into<Member>) -> Option<&MethodAdequacy> {
        let member = member.into();
        self.rows.iter().find(|r| r.member == member)
    }

    /// The per-method scales s_k (median family distance; 1 for methods not
    /// compared).
    pub fn scales(&self) -> DistanceScales {
        let mut s = DistanceScales::unit();
        for r in &self.rows {
            *s.0.get_mut(r.member) = r.scale;
        }
        s
    }

    /// The ensemble of eq. (5): weights w_k and scales s_k.
    pub fn ensemble(&self) -> Ensemble {
        Ensemble {
            weights: self.rows.iter().map(|r| (r.member, r.weight)).collect(),
            scales: self.scales(),
        }
    }
}

/// A base image prepared for every compared method: the features of its
/// centre window and of its decoy places.
struct Prepared {
    features: Vec<Features>,
}

/// Measures and scores the adequacy of `config.methods` for `base` (one
/// landscape): families at every step through the full pipeline `signal`,
/// the criteria, C5 against decoy windows of the same base, and eq. (3)–(6).
///
/// # Errors
/// An invalid configuration ([`AdequacyConfig::validate`],
/// [`SignalConfig::validate`]), a base too small for n·h
/// ([`Windows::for_base`]), [`Error::CircularShiftFamily`],
/// [`Error::FlatTerrain`] for a featureless base, and the errors of
/// [`AdequacyProfile::from_measurements`].
pub fn assess(
    base: &GrayImage,
    signal: &SignalConfig,
    methods: &Methods,
    config: &AdequacyConfig,
) -> Result<AdequacyProfile> {
    assess_with_appearance(base, &[], signal, methods, config)
}

/// [`assess`] with C5 members of a **band swap**: `appearance` holds the
/// same ground as `base` seen otherwise (another band of the map, another
/// sensor or date; each the size of `base`, co-registered), and the centre
/// window of each is one more C5 query of the base's own checkpoint, next
/// to [`Perturbation::standard_set`]'s. A member that cannot tell its own
/// place from the decoys across the change of band loses weight.
///
/// # Errors
/// As [`assess`]; [`Error::LengthMismatch`] for an `appearance` image of
/// another size than `base`.
pub fn assess_with_appearance(
    base: &GrayImage,
    appearance: &[GrayImage],
    signal: &SignalConfig,
    methods: &Methods,
    config: &AdequacyConfig,
) -> Result<AdequacyProfile> {
    config.validate()?;
    if let Some(a) = appearance
        .iter()
        .find(|a| (a.width(), a.height()) != (base.width(), base.height()))
    {
        return Err(Error::LengthMismatch {
            reference: base.width() * base.height(),
            observed: a.width() * a.height(),
        });
    }
    let windows = config.windows(base)?;
    let which = &config.members();
    let prep = |img: &GrayImage| prepare_image(img, signal, methods, which);
    let centre = Prepared {
        features: prep(&windows.centre(base)?)?,
    };
    let mut per_method: Vec<Measurements> = which
        .iter()
        .map(|&m| Measurements {
            member: m,
            sequences: Vec::new(),
            discrimination: None,
        })
        .collect();
    for &step in &config.steps {
        let fam = family::build(base, &windows, config.kind, step, config.n)?;
        let right = fam.right.iter().map(prep).collect::<Result<Vec<_>>>()?;
        let left = fam.left.iter().map(prep).collect::<Result<Vec<_>>>()?;
        for (k, meas) in per_method.iter_mut().enumerate() {
            let d = methods.get(meas.member.method);
            let side = |members: &[Vec<Features>]| -> Vec<f64> {
                members
                    .iter()
                    .map(|f| d.distance(&centre.features[k], &f[k]))
                    .collect()
            };
            meas.sequences.push((
                step,
                DistanceSequence {
                    zero: 0.0,
                    right: side(&right),
                    left: side(&left),
                },
            ));
        }
    }
    if config.discrimination {
        let c5 =
            discrimination_of_base(base, appearance, &windows, signal, methods, config, &centre)?;
        for (meas, c) in per_method.iter_mut().zip(c5) {
            meas.discrimination = Some(c);
        }
    }
    let mut profile = AdequacyProfile::from_measurements(
        per_method,
        config.kind,
        config.alpha,
        config.normalization,
        config.epsilon,
    )?;
    profile.windows = Some(windows);
    Ok(profile)
}

/// The 8 decoy offsets of C5 for one base: the windows at (±m, ±m), (±m, 0)
/// and (0, ±m), m the margin: the corners and edge midpoints of the base.
pub fn decoy_offsets(windows: &Windows) -> Vec<(i64, i64)> {
    let m = windows.margin_px as i64;
    let mut out = Vec::with_capacity(8);
    for dy in [-m, 0, m] {
        for dx in [-m, 0, m] {
            if (dx, dy) != (0, 0) {
                out.push((dx, dy));
            }
        }
    }
    out
}

/// The queries of C5 for one base: [`Perturbation::standard_set`] applied to
/// the base (centre window cut after), the centre window of each
/// `appearance` image (a band swap: the same ground seen otherwise, see
/// [`assess_with_appearance`]), and the members j = ±1 of the shift
/// families of every step in `shift_steps_px`, along x and along y.
///
/// # Errors
/// Those of [`Perturbation::apply`] and [`Windows::centre`].
pub fn discrimination_queries(
    base: &GrayImage,
    appearance: &[GrayImage],
    windows: &Windows,
    shift_steps_px: &[usize],
    seed: u64,
) -> Result<Vec<GrayImage>> {
    let mut out = Vec::new();
    for p in Perturbation::standard_set(seed) {
        out.push(windows.centre(&p.apply(base)?)?);
    }
    for a in appearance {
        out.push(windows.centre(a)?);
    }
    for &step in shift_steps_px {
        let s = step.clamp(1, windows.margin_px.max(1)) as i64;
        for (dx, dy) in [(s, 0), (-s, 0), (0, s), (0, -s)] {
            if let Ok(w) = windows.cut(base, dx, dy) {
                out.push(w);
            }
        }
    }
    Ok(out)
}

/// The shift steps whose ±1 members enter C5: the family steps for a shift
/// family, 1 pixel otherwise.
pub fn discrimination_steps(config: &AdequacyConfig) -> Vec<usize> {
    match config.kind {
        FamilyKind::Shift { .. } => config.steps.iter().map(|s| s.max(1.0) as usize).collect(),
        _ => vec![1],
    }
}

/// C5 **discrimination** of each method: the fraction of `queries` (each a
/// perturbed member of candidate `truth`) that the method does *not*
/// identify as its own candidate, i.e. whose distance to its own candidate
/// is not strictly smaller than to every other candidate.
///
/// `candidates[c][k]` and `queries[q].1[k]` are the prepared features of
/// method `which[k]`. Range [0, 1]; **lower is better**; 0 when every query
/// finds its own candidate (DESIGN.md §6). α_5 = 0 reproduces the paper.
///
/// # Errors
/// [`Error::InvalidParameter`] (field `queries`) for no queries, fewer than
/// two candidates, or a `truth` index out of range.
pub fn discrimination(
    which: &[Member],
    methods: &Methods,
    candidates: &[Vec<Features>],
    queries: &[(usize, Vec<Features>)],
) -> Result<Vec<f64>> {
    if queries.is_empty() || candidates.len() < 2 {
        return Err(Error::invalid(
            "queries",
            format!("{} queries, {} candidates", queries.len(), candidates.len()),
            "discrimination needs at least one query and two candidates",
        ));
    }
    if let Some((t, _)) = queries.iter().find(|(t, _)| *t >= candidates.len()) {
        return Err(Error::invalid(
            "queries",
            t,
            "a query's own candidate index is out of range",
        ));
    }
    Ok(which
        .iter()
        .enumerate()
        .map(|(k, &m)| {
            let d = methods.get(m.method);
            let wrong = queries
                .iter()
                .filter(|(truth, q)| {
                    let own = d.distance(&candidates[*truth][k], &q[k]);
                    candidates
                        .iter()
                        .enumerate()
                        .any(|(c, f)| c != *truth && d.distance(&f[k], &q[k]) <= own)
                })
                .count();
            wrong as f64 / queries.len() as f64
        })
        .collect())
}

fn discrimination_of_base(
    base: &GrayImage,
    appearance: &[GrayImage],
    windows: &Windows,
    signal: &SignalConfig,
    methods: &Methods,
    config: &AdequacyConfig,
    centre: &Prepared,
) -> Result<Vec<f64>> {
    let which = &config.members();
    let mut candidates = vec![centre.features.clone()];
    for (dx, dy) in decoy_offsets(windows) {
        let img = windows.cut(base, dx, dy)?;
        // A featureless decoy (water, a uniform field) cannot be confused
        // with anything: skip it.
        match prepare_image(&img, signal, methods, which) {
            Ok(f) => candidates.push(f),
            Err(Error::FlatTerrain { .. }) => continue,
            Err(e) => return Err(e),
        }
    }
    let mut queries = Vec::new();
    let steps = discrimination_steps(config);
    let first = Perturbation::standard_set(config.seed).len();
    let swapped = first..first + appearance.len();
    let all = discrimination_queries(base, appearance, windows, &steps, config.seed)?;
    for (q, img) in all.iter().enumerate() {
        match prepare_image(img, signal, methods, which) {
            Ok(f) => queries.push((0, f)),
            // A flat band-swapped window (a band without contrast there)
            // says nothing about the members: skipped, as a flat decoy.
            Err(Error::FlatTerrain { .. }) if swapped.contains(&q) => continue,
            Err(e) => return Err(e),
        }
    }
    if candidates.len() < 2 {
        // No decoy with contrast: nothing to confuse the base with.
        return Ok(vec![0.0; which.len()]);
    }
    discrimination(which, methods, &candidates, &queries)
}

/// Global scales from several profiles: per member, the median of the
/// profiles' scales.
pub fn pooled_scales(profiles: &[AdequacyProfile]) -> DistanceScales {
    let samples = PerMember::from_fn(|m| {
        profiles
            .iter()
            .filter_map(|p| p.row(m).map(|r| r.scale))
            .collect::<Vec<f64>>()
    });
    DistanceScales::from_samples(&samples)
}

#[cfg(test)]
mod tests;
