//! The integral recognition metric D_A (paper §3.5, eq. 5) with per-method
//! normalisation of distances (DESIGN.md §6).
//!
//! D_A(S_cur, R_i) = Σ_k w_k D̃_k(S_cur, R_i), D̃_k = D_k / s_k: each method's
//! distance is divided by its scale s_k ([`DistanceScales`]) before the
//! weighted sum, so that no method dominates by its units (FT's normalised
//! spectra give distances near 0.1, DTW on profiles near 10). The weights
//! w_k come from the adequacy profile (eq. 6).
//!
//! The reference base reuses the same pieces: it stores one [`Ensemble`] per
//! checkpoint (or one global) and calls [`Ensemble::distance`] for each
//! candidate.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::imagery::{GrayImage, Representation, orientation_image, structural_image};
use crate::method::{Features, Member, Methods, PerMember};
use crate::pipeline::SignalConfig;
use crate::signal::{Linearization, Signal};

/// The structural image of `image` in `representation` (no geometric
/// correction): C_s itself, or the orientation image of C_s made at twice
/// the size ([`orientation_image`], channels stacked).
///
/// # Errors
/// Those of [`structural_image`], e.g. [`Error::FlatTerrain`].
pub fn structural_in(
    image: &GrayImage,
    config: &SignalConfig,
    representation: Representation,
) -> Result<GrayImage> {
    match representation {
        Representation::Brightness => structural_image(image, config, None),
        Representation::Orientation => {
            let twice = SignalConfig {
                size: 2 * config.size,
                ..config.clone()
            };
            let o = orientation_image(&structural_image(image, &twice, None)?)?;
            crate::imagery::window_channels(&o, 3, 0, 0, config.size)
                .ok_or(Error::FlatTerrain { std_dev: 0.0 })
        }
    }
}

/// The whole pipeline for one image and a list of members: the structural
/// image of each representation used ([`structural_in`]), each member's
/// linearisation (computed once per distinct representation and operator),
/// then each member's prepared features. Returns the features in the order
/// of `which`.
///
/// # Errors
/// Those of [`structural_image`], e.g. [`Error::FlatTerrain`].
pub fn prepare_image(
    image: &GrayImage,
    config: &SignalConfig,
    methods: &Methods,
    which: &[Member],
) -> Result<Vec<Features>> {
    let mut images: Vec<(Representation, GrayImage)> = Vec::new();
    let mut signals: Vec<(Representation, Linearization, Signal)> = Vec::new();
    let mut out = Vec::with_capacity(which.len());
    for &m in which {
        let rep = m.representation;
        if !images.iter().any(|(r, _)| *r == rep) {
            images.push((rep, structural_in(image, config, rep)?));
        }
        let op = *config.linearization.get(m.method);
        let idx = match signals.iter().position(|(r, o, _)| *r == rep && *o == op) {
            Some(i) => i,
            None => {
                let img = &images.iter().find(|(r, _)| *r == rep).map(|x| &x.1);
                let Some(img) = img else { continue };
                signals.push((rep, op, Signal::linearize_channels(img, rep.channels(), op)));
                signals.len() - 1
            }
        };
        out.push(methods.get(m.method).prepare(&signals[idx].2));
    }
    Ok(out)
}

/// The per-member scale s_k of D̃_k = D_k / s_k: typically the median
/// distance between a reference and the members of its own artificial
/// families (see [`DistanceScales::from_samples`]). Every scale is finite and
/// > 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistanceScales(pub PerMember<f64>);

impl DistanceScales {
    /// All scales 1 (no normalisation).
    pub fn unit() -> Self {
        DistanceScales(PerMember::from_fn(|_| 1.0))
    }

    /// The median of each member's sample of distances; a member with no
    /// sample, or a median of 0, gets scale 1.
    pub fn from_samples(samples: &PerMember<Vec<f64>>) -> Self {
        DistanceScales(PerMember::from_fn(|m| {
            let med = median(samples.get(m));
            if med.is_finite() && med > 0.0 {
                med
            } else {
                1.0
            }
        }))
    }

    /// s_k of `member`.
    pub fn get(&self, member: impl Into<Member>) -> f64 {
        *self.0.get(member)
    }
}

/// Median of a sample (mean of the two middle values for an even count),
/// NaN for an empty one.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// An ensemble of members (recognition methods on representations):
/// weights w_k (eq. 6) and scales s_k.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ensemble {
    /// (member, w_k): the members of the ensemble and their weights, ≥ 0,
    /// summing to 1.
    pub weights: Vec<(Member, f64)>,
    /// The per-member scales s_k.
    pub scales: DistanceScales,
}

impl Ensemble {
    /// An ensemble, validated.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `weights`) for no methods, a
    /// method twice, a weight < 0 or non-finite, or weights that do not sum
    /// to 1 (±1e-6); (field `scales`) for a scale ≤ 0 or non-finite.
    pub fn new(weights: Vec<(Member, f64)>, scales: DistanceScales) -> Result<Self> {
        if weights.is_empty() {
            return Err(Error::invalid(
                "weights",
                "none",
                "name at least one method",
            ));
        }
        for (i, (m, w)) in weights.iter().enumerate() {
            if weights[..i].iter().any(|(p, _)| p == m) {
                return Err(Error::DuplicateMethod { name: m.code() });
            }
            if !(w.is_finite() && *w >= 0.0) {
                return Err(Error::invalid(
                    "weights",
                    format!("{}={w}", m.code()),
                    "weights must be finite and ≥ 0",
                ));
            }
            let s = scales.get(*m);
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::invalid(
                    "scales",
                    format!("{}={s}", m.code()),
                    "scales must be finite and > 0",
                ));
            }
        }
        let sum: f64 = weights.iter().map(|(_, w)| w).sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(Error::invalid("weights", sum, "the weights must sum to 1"));
        }
        Ok(Ensemble { weights, scales })
    }

    /// Equal weights 1/m over `methods` (the baseline the adequacy weights
    /// must beat).
    ///
    /// # Errors
    /// As [`Ensemble::new`].
    pub fn equal(methods: &[Member], scales: DistanceScales) -> Result<Self> {
        let w = 1.0 / methods.len().max(1) as f64;
        Ensemble::new(methods.iter().map(|&m| (m, w)).collect(), scales)
    }

    /// D_A = Σ_k w_k D_k / s_k (eq. 5) from the distances of each method of
    /// the ensemble.
    ///
    /// Range [0, ∞); **smaller is more similar**, 0 when every method gives 0.
    ///
    /// # Errors
    /// As [`integral_distance`].
    pub fn distance(&self, distances: &PerMember<Option<f64>>) -> Result<f64> {
        integral_distance(distances, &self.weights, &self.scales)
    }
}

/// D_A = Σ_k w_k D_k / s_k (eq. 5): the integral recognition metric from the
/// distances `distances` of the methods in `weights`.
///
/// Range [0, ∞); **smaller is more similar**. A method with weight 0 need not
/// have a distance.
///
/// # Errors
/// [`Error::InvalidParameter`] (field `distances`) when a method with a
/// positive weight has no distance, or a distance that is negative or not
/// finite.
pub fn integral_distance(
    distances: &PerMember<Option<f64>>,
    weights: &[(Member, f64)],
    scales: &DistanceScales,
) -> Result<f64> {
    let mut total = 0.0;
    for &(m, w) in weights {
        if w == 0.0 {
            continue;
        }
        let d = distances.get(m).ok_or_else(|| {
            Error::invalid(
                "distances",
                m.label(),
                "the ensemble weights this method but no distance was given for it",
            )
        })?;
        if !(d.is_finite() && d >= 0.0) {
            return Err(Error::invalid(
                "distances",
                format!("{}={d}", m.code()),
                "distances must be finite and ≥ 0",
            ));
        }
        total += w * d / scales.get(m);
    }
    Ok(total)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::method::Method;

    #[test]
    fn integral_distance_divides_by_scales_before_weighting() {
        let mut d = PerMember::from_fn(|_| None);
        d.brightness.ft = Some(0.1);
        d.orientation.dtw = Some(10.0);
        let mut s = DistanceScales::unit();
        s.0.brightness.ft = 0.2;
        s.0.orientation.dtw = 20.0;
        let dtw_o = Member {
            method: Method::Dtw,
            representation: Representation::Orientation,
        };
        let e = Ensemble::new(vec![(Method::Fourier.into(), 0.5), (dtw_o, 0.5)], s).unwrap();
        assert!((e.distance(&d).unwrap() - 0.5).abs() < 1e-12);
        let mut missing = d.clone();
        missing.orientation.dtw = None;
        assert!(e.distance(&missing).is_err());
    }

    #[test]
    fn ensembles_refuse_bad_weights_and_duplicate_methods() {
        let s = DistanceScales::unit();
        assert!(Ensemble::new(vec![], s.clone()).is_err());
        let (ft, dtw): (Member, Member) = (Method::Fourier.into(), Method::Dtw.into());
        assert!(Ensemble::new(vec![(ft, 0.7)], s.clone()).is_err());
        assert!(Ensemble::new(vec![(ft, 0.5), (ft, 0.5)], s.clone()).is_err());
        assert!(Ensemble::new(vec![(ft, -1.0), (dtw, 2.0)], s).is_err());
    }

    #[test]
    fn median_of_even_and_odd_samples() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
        let mut samples = PerMember::<Vec<f64>>::from_fn(|_| Vec::new());
        samples.brightness.am = vec![2.0, 4.0, 6.0];
        let s = DistanceScales::from_samples(&samples);
        assert_eq!(s.get(Method::Amplitude), 4.0);
        assert_eq!(s.get(Method::Dtw), 1.0);
    }
}
