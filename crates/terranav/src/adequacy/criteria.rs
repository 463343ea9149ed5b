//! The adequacy criteria C1–C4 of one method on one artificial family
//! (paper §3.4; the formulas are the project's, DESIGN.md §5, since the
//! paper's own, from Rzayev et al. 2024, are not published).
//!
//! All criteria are computed from the distance sequence of a family
//! Ω_h = {S_j}, j = −n..n (eq. 2): R_j = D(S_0, S_{+j}) and
//! L_j = D(S_0, S_{−j}), j = 1..n, with R_0 = L_0 = D(S_0, S_0).
//! They are **scale-free** (unchanged when every distance is multiplied by
//! c > 0, up to the guard ε₀ = 1e-12) and **lower is better**.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The guard ε₀ = 1e-12 added to denominators and ratios (DESIGN.md §5), so
/// a zero never divides.
pub const EPSILON_0: f64 = 1e-12;

/// The distance sequence of one method on one family: D_k(S_0, S_j) for
/// j = −n..n, split into its two sides.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistanceSequence {
    /// R_0 = L_0 = D(S_0, S_0): 0 for every method on identical signals.
    pub zero: f64,
    /// R_j = D(S_0, S_{+j}), j = 1..n (index 0 holds j = 1).
    pub right: Vec<f64>,
    /// L_j = D(S_0, S_{−j}), j = 1..n (index 0 holds j = 1).
    pub left: Vec<f64>,
}

impl DistanceSequence {
    /// A sequence with R_0 = L_0 = 0, validated.
    ///
    /// # Errors
    /// See [`DistanceSequence::validate`].
    pub fn new(right: Vec<f64>, left: Vec<f64>) -> Result<Self> {
        let seq = DistanceSequence {
            zero: 0.0,
            right,
            left,
        };
        seq.validate()?;
        Ok(seq)
    }

    /// Number n of members on each side.
    pub fn n(&self) -> usize {
        self.right.len()
    }

    /// Checks the sequence: n ≥ 1 on both sides, equal lengths, every
    /// distance finite and ≥ 0, and not all of R_j, L_j zero.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `n`) for an empty side,
    /// [`Error::LengthMismatch`] for sides of different lengths,
    /// [`Error::InvalidParameter`] (field `distance`) for a negative or
    /// non-finite value, [`Error::DegenerateFamily`] when every distance is
    /// zero (the method cannot see the transformation at all, so no
    /// criterion is defined).
    pub fn validate(&self) -> Result<()> {
        if self.right.is_empty() || self.left.is_empty() {
            return Err(Error::invalid(
                "n",
                0,
                "a family needs at least one member on each side (n ≥ 1)",
            ));
        }
        if self.right.len() != self.left.len() {
            return Err(Error::LengthMismatch {
                reference: self.right.len(),
                observed: self.left.len(),
            });
        }
        for &d in std::iter::once(&self.zero)
            .chain(&self.right)
            .chain(&self.left)
        {
            if !(d.is_finite() && d >= 0.0) {
                return Err(Error::invalid(
                    "distance",
                    d,
                    "distances must be finite and ≥ 0",
                ));
            }
        }
        if self.right.iter().chain(&self.left).all(|&d| d == 0.0) {
            return Err(Error::DegenerateFamily {
                context: String::new(),
                n: self.right.len(),
            });
        }
        Ok(())
    }

    /// The pooled increments Δ = {R_j − R_{j−1}, L_j − L_{j−1}}, j = 1..n.
    fn increments(&self) -> Vec<f64> {
        let side = |s: &[f64]| {
            let mut prev = self.zero;
            s.iter()
                .map(|&d| {
                    let inc = d - prev;
                    prev = d;
                    inc
                })
                .collect::<Vec<_>>()
        };
        let mut all = side(&self.right);
        all.extend(side(&self.left));
        all
    }

    /// P_j = R_j + L_j, j = 1..n.
    fn pairs(&self) -> impl Iterator<Item = f64> + '_ {
        self.right.iter().zip(&self.left).map(|(r, l)| r + l)
    }
}

/// C1, **uniformity**: how evenly the distance grows with the shift.
///
/// With the pooled increments Δ = {R_j − R_{j−1}, L_j − L_{j−1}}, j = 1..n
/// (2n values), C1 = σ_Δ / (|mean Δ| + ε₀): the coefficient of variation of
/// the increments, σ the population standard deviation (divide by 2n).
///
/// Range [0, ∞); **lower is better**; 0 for equal steps (a distance exactly
/// linear in the shift). Scale-free.
pub fn uniformity(seq: &DistanceSequence) -> f64 {
    let inc = seq.increments();
    let count = inc.len() as f64;
    let mean = inc.iter().sum::<f64>() / count;
    let var = inc.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / count;
    var.sqrt() / (mean.abs() + EPSILON_0)
}

/// C2, **symmetry**: whether shifts by +j·h and −j·h look equally far.
///
/// C2 = Σ_j |R_j − L_j| / (Σ_j (R_j + L_j) + ε₀).
///
/// Range [0, 1]; **lower is better**; 0 for a symmetric profile. Scale-free.
pub fn symmetry(seq: &DistanceSequence) -> f64 {
    let num: f64 = seq
        .right
        .iter()
        .zip(&seq.left)
        .map(|(r, l)| (r - l).abs())
        .sum();
    let den: f64 = seq.pairs().sum();
    num / (den + EPSILON_0)
}

/// C3, **convergence rate**: how small the distance of the nearest members is
/// compared with the farthest.
///
/// With P_j = R_j + L_j: C3 = P_1 / (max_j P_j + ε₀).
///
/// Range [0, 1]; **lower is better** (the distance rises steeply away from
/// the reference, so close members are told from far ones); 1/n for a
/// distance linear in the shift, 1 when the first step already reaches the
/// maximum. Scale-free.
pub fn convergence_rate(seq: &DistanceSequence) -> f64 {
    let p1 = seq.pairs().next().unwrap_or(0.0);
    let max = seq.pairs().fold(0.0_f64, f64::max);
    p1 / (max + EPSILON_0)
}

/// C1, C2, C3 of one method on one family.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShiftCriteria {
    /// C1 uniformity, [0, ∞), lower is better ([`uniformity`]).
    pub c1: f64,
    /// C2 symmetry, [0, 1], lower is better ([`symmetry`]).
    pub c2: f64,
    /// C3 convergence rate, [0, 1], lower is better ([`convergence_rate`]).
    pub c3: f64,
}

impl ShiftCriteria {
    /// C1–C3 of a validated sequence.
    ///
    /// # Errors
    /// Those of [`DistanceSequence::validate`].
    pub fn of(seq: &DistanceSequence) -> Result<Self> {
        seq.validate()?;
        Ok(ShiftCriteria {
            c1: uniformity(seq),
            c2: symmetry(seq),
            c3: convergence_rate(seq),
        })
    }

    /// The three values in order C1, C2, C3.
    pub fn as_array(&self) -> [f64; 3] {
        [self.c1, self.c2, self.c3]
    }
}

/// Sensitivity coefficients of one method from two families with steps
/// d1 < d2 (the paper's Table 3).
///
/// u_i = (C_i(d2) + ε₀) / (C_i(d1) + ε₀) for i = 1..3 and u_k = u_1 + u_2 + u_3
/// (DESIGN.md §5; exactly the paper's Table 3 from its Tables 1–2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// u_1 = C1(d2) / C1(d1).
    pub u1: f64,
    /// u_2 = C2(d2) / C2(d1).
    pub u2: f64,
    /// u_3 = C3(d2) / C3(d1).
    pub u3: f64,
    /// u_k = u_1 + u_2 + u_3.
    pub uk: f64,
}

impl Sensitivity {
    /// The coefficients from the criteria at the smaller step `d1` and the
    /// larger step `d2`.
    pub fn between(d1: &ShiftCriteria, d2: &ShiftCriteria) -> Self {
        let ratio = |b: f64, a: f64| (b + EPSILON_0) / (a + EPSILON_0);
        let u1 = ratio(d2.c1, d1.c1);
        let u2 = ratio(d2.c2, d1.c2);
        let u3 = ratio(d2.c3, d1.c3);
        Sensitivity {
            u1,
            u2,
            u3,
            uk: u1 + u2 + u3,
        }
    }

    /// C4, **sensitivity**: C4 = 1 / u_k.
    ///
    /// Range (0, ∞); **lower is better** (a large u_k, i.e. criteria that
    /// react to the step, is what the paper calls robustness: its Table 3
    /// text reads WT's larger u_k as "superior robustness").
    pub fn c4(&self) -> f64 {
        1.0 / self.uk
    }

    /// u_1, u_2, u_3, u_k in order.
    pub fn as_array(&self) -> [f64; 4] {
        [self.u1, self.u2, self.u3, self.uk]
    }
}

/// The paper's Table 4 rule: per criterion, each method's share of the
/// sensitivity coefficient, w_i(m) = u_i(m) / Σ_r u_i(r) (the C4 row with
/// u_k).
///
/// This is eq. (6) with Φ = 1/u_i and ε = 0: **higher u is a higher weight**.
/// Returns one `[C1, C2, C3, C4]` row per method, in the order given; each
/// column sums to 1.
///
/// # Errors
/// [`Error::InvalidParameter`] (field `methods`) for an empty list or a
/// column whose coefficients sum to zero or are not finite.
pub fn sensitivity_weights(sensitivities: &[Sensitivity]) -> Result<Vec<[f64; 4]>> {
    if sensitivities.is_empty() {
        return Err(Error::invalid(
            "methods",
            "none",
            "sensitivity weights need at least one method",
        ));
    }
    let mut out = vec![[0.0; 4]; sensitivities.len()];
    for i in 0..4 {
        let total: f64 = sensitivities.iter().map(|s| s.as_array()[i]).sum();
        if !(total.is_finite() && total > 0.0) {
            return Err(Error::invalid(
                "sensitivity",
                total,
                format!(
                    "the u_{} coefficients must have a positive finite sum",
                    i + 1
                ),
            ));
        }
        for (row, s) in out.iter_mut().zip(sensitivities) {
            row[i] = s.as_array()[i] / total;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seq(right: &[f64], left: &[f64]) -> DistanceSequence {
        DistanceSequence::new(right.to_vec(), left.to_vec()).unwrap()
    }

    #[test]
    fn a_linear_symmetric_profile_has_zero_c1_and_c2_and_c3_of_one_over_n() {
        for n in 1..=7 {
            let d: Vec<f64> = (1..=n).map(|j| 0.3 * j as f64).collect();
            let c = ShiftCriteria::of(&seq(&d, &d)).unwrap();
            assert!(c.c1.abs() < 1e-9, "n = {n}: C1 = {}", c.c1);
            assert!(c.c2.abs() < 1e-12, "n = {n}: C2 = {}", c.c2);
            assert!(
                (c.c3 - 1.0 / n as f64).abs() < 1e-9,
                "n = {n}: C3 = {}",
                c.c3
            );
        }
    }

    #[test]
    fn criteria_are_unchanged_when_every_distance_is_scaled() {
        let s = seq(&[0.2, 0.5, 0.6, 1.1], &[0.1, 0.7, 0.65, 0.9]);
        let base = ShiftCriteria::of(&s).unwrap();
        for c in [1e-3, 0.5, 7.0, 1e4] {
            let scaled = seq(
                &s.right.iter().map(|d| d * c).collect::<Vec<_>>(),
                &s.left.iter().map(|d| d * c).collect::<Vec<_>>(),
            );
            let got = ShiftCriteria::of(&scaled).unwrap();
            for (a, b) in base.as_array().iter().zip(got.as_array()) {
                assert!(
                    (a - b).abs() <= 1e-8 * a.abs().max(1.0),
                    "c = {c}: {a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn swapping_the_two_sides_leaves_the_criteria_unchanged() {
        let s = seq(&[0.2, 0.5, 0.6, 1.1], &[0.1, 0.7, 0.65, 0.9]);
        let swapped = seq(&s.left, &s.right);
        let a = ShiftCriteria::of(&s).unwrap();
        let b = ShiftCriteria::of(&swapped).unwrap();
        for (x, y) in a.as_array().iter().zip(b.as_array()) {
            assert!((x - y).abs() < 1e-15, "{x} vs {y}");
        }
    }

    #[test]
    fn an_asymmetric_and_uneven_profile_scores_worse_than_a_linear_one() {
        let linear = ShiftCriteria::of(&seq(&[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0])).unwrap();
        let bad = ShiftCriteria::of(&seq(&[2.9, 3.0, 3.0], &[0.5, 0.6, 3.0])).unwrap();
        assert!(bad.c1 > linear.c1 + 0.5);
        assert!(bad.c2 > linear.c2 + 0.2);
        assert!(bad.c3 > linear.c3 + 0.2);
        assert!(bad.c2 <= 1.0 && bad.c3 <= 1.0);
    }

    #[test]
    fn a_family_whose_distances_are_all_zero_is_refused() {
        let err = DistanceSequence::new(vec![0.0; 3], vec![0.0; 3]).unwrap_err();
        assert!(matches!(err, Error::DegenerateFamily { n: 3, .. }), "{err}");
        assert!(err.to_string().contains("zero"), "{err}");
    }

    #[test]
    fn empty_unequal_negative_and_nan_sequences_are_refused() {
        assert!(matches!(
            DistanceSequence::new(vec![], vec![]),
            Err(Error::InvalidParameter { field, .. }) if field == "n"
        ));
        assert!(matches!(
            DistanceSequence::new(vec![1.0, 2.0], vec![1.0]),
            Err(Error::LengthMismatch { .. })
        ));
        assert!(DistanceSequence::new(vec![-1.0], vec![1.0]).is_err());
        assert!(DistanceSequence::new(vec![f64::NAN], vec![1.0]).is_err());
    }

    #[test]
    fn sensitivity_is_the_ratio_of_the_criteria_and_c4_its_inverse_sum() {
        let d1 = ShiftCriteria {
            c1: 0.5,
            c2: 0.25,
            c3: 0.2,
        };
        let d2 = ShiftCriteria {
            c1: 1.0,
            c2: 0.25,
            c3: 0.6,
        };
        let s = Sensitivity::between(&d1, &d2);
        assert!((s.u1 - 2.0).abs() < 1e-9);
        assert!((s.u2 - 1.0).abs() < 1e-9);
        assert!((s.u3 - 3.0).abs() < 1e-9);
        assert!((s.uk - 6.0).abs() < 1e-9);
        assert!((s.c4() - 1.0 / 6.0).abs() < 1e-9);
    }

    #[test]
    fn sensitivity_weight_columns_sum_to_one_and_follow_u() {
        let a = Sensitivity {
            u1: 1.0,
            u2: 3.0,
            u3: 2.0,
            uk: 6.0,
        };
        let b = Sensitivity {
            u1: 3.0,
            u2: 1.0,
            u3: 2.0,
            uk: 6.0,
        };
        let w = sensitivity_weights(&[a, b]).unwrap();
        assert_eq!(w[0], [0.25, 0.75, 0.5, 0.5]);
        assert_eq!(w[1], [0.75, 0.25, 0.5, 0.5]);
        assert!(sensitivity_weights(&[]).is_err());
    }
}
