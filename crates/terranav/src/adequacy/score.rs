//! Normalisation of the criteria across methods, the integral score Φ_k
//! (eq. 3), the selection M* (eq. 4) and the ensemble weights w_k (eq. 6).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Number of criteria: C1–C4 (the paper's) and C5 (the project's).
pub const CRITERIA: usize = 5;

/// The criterion weights α_1..α_5 of eq. (3): each ≥ 0, summing to 1.
///
/// α_5 weights the project's C5 discrimination; α_5 = 0 is the paper's
/// eq. (3) over C1–C4 alone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "[f64; CRITERIA]", into = "[f64; CRITERIA]")]
pub struct Alpha([f64; CRITERIA]);

impl Alpha {
    /// The paper's setting (§3.4, footnote 1): α = (0.25, 0.25, 0.25, 0.25, 0).
    pub const PAPER: Alpha = Alpha([0.25, 0.25, 0.25, 0.25, 0.0]);

    /// The project's default, chosen by measurement (README, "Adequacy"):
    /// α = (0, 0, 0, 0, 1), i.e. Φ is the normalised C5 discrimination.
    ///
    /// `terranav identify` on 20 tiles of the five bundled aerial images
    /// (360 perturbed queries): the global adaptive ensemble reached 95.0 %
    /// top-1 with this α against 92.2 % for the best single method (FT),
    /// 91.9 % for equal weights and 91.7 % with the paper's α; on 45 tiles
    /// 94.3 % against 92.1 %. Each of C1–C4 alone, and mixes such as
    /// (0.1, 0.1, 0.1, 0.1, 0.6), did worse (90.0–93.1 %): C1–C4 describe
    /// the *shape* of a distance profile, not whether the method tells places
    /// apart. The measurement chose among the α tried on the same images, so
    /// it is a choice, not an out-of-sample result.
    pub const PROJECT: Alpha = Alpha([0.0, 0.0, 0.0, 0.0, 1.0]);

    /// Validates α: 4 or 5 finite values ≥ 0 that sum to 1 (±1e-6); a missing
    /// α_5 is 0.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `alpha`) naming the fault.
    pub fn new(values: &[f64]) -> Result<Self> {
        let text = values
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(",");
        if !(values.len() == 4 || values.len() == CRITERIA) {
            return Err(Error::invalid(
                "alpha",
                text,
                format!("give 4 (C1–C4) or 5 (C1–C5) weights, not {}", values.len()),
            ));
        }
        if let Some(v) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(Error::invalid(
                "alpha",
                text,
                format!("every weight must be finite and ≥ 0 ({v} is not)"),
            ));
        }
        let sum: f64 = values.iter().sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(Error::invalid(
                "alpha",
                text,
                format!("the weights must sum to 1 (they sum to {sum})"),
            ));
        }
        let mut a = [0.0; CRITERIA];
        a[..values.len()].copy_from_slice(values);
        Ok(Alpha(a))
    }

    /// Parses `a1,a2,a3,a4[,a5]`, or the names `paper` and `project`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `alpha`) for a value that is not a
    /// number, and those of [`Alpha::new`].
    pub fn parse(text: &str) -> Result<Self> {
        match text.trim() {
            "paper" => return Ok(Alpha::PAPER),
            "project" | "default" => return Ok(Alpha::PROJECT),
            _ => {}
        }
        let values = text
            .split(',')
            .map(|v| {
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| Error::invalid("alpha", text, format!("{v:?} is not a number")))
            })
            .collect::<Result<Vec<_>>>()?;
        Alpha::new(&values)
    }

    /// α_1..α_5.
    pub fn values(&self) -> [f64; CRITERIA] {
        self.0
    }
}

impl Default for Alpha {
    fn default() -> Self {
        Alpha::PROJECT
    }
}

impl TryFrom<[f64; CRITERIA]> for Alpha {
    type Error = Error;
    fn try_from(values: [f64; CRITERIA]) -> Result<Self> {
        Alpha::new(&values)
    }
}

impl From<Alpha> for [f64; CRITERIA] {
    fn from(a: Alpha) -> Self {
        a.0
    }
}

impl std::fmt::Display for Alpha {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.0.iter().map(|v| format!("{v}")).collect();
        write!(f, "({})", parts.join(", "))
    }
}

/// How each criterion is normalised across the compared methods before
/// eq. (3), so criteria of different ranges weigh alike.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriterionNormalization {
    /// Ĉ_ik = C_ik / Σ_r C_ir (DESIGN.md §5): the column sums to 1.
    #[default]
    Sum,
    /// Ĉ_ik = C_ik / max_r C_ir: the worst method scores 1.
    Max,
}

impl std::str::FromStr for CriterionNormalization {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "sum" => Ok(CriterionNormalization::Sum),
            "max" => Ok(CriterionNormalization::Max),
            _ => Err(Error::invalid("normalization", s, "expected sum or max")),
        }
    }
}

/// Normalises each criterion (column) across the methods (rows).
///
/// `criteria[k][i]` is C_{i+1} of method k, `None` when not measured (C4
/// needs two steps, C5 candidates). A column whose values are all zero
/// normalises to zeros (every method equally good); a column with a `None`
/// normalises to zeros too, and must have α_i = 0 (checked by
/// [`integral_scores`]).
pub fn normalize(
    criteria: &[[Option<f64>; CRITERIA]],
    how: CriterionNormalization,
) -> Vec<[f64; CRITERIA]> {
    let mut out = vec![[0.0; CRITERIA]; criteria.len()];
    for i in 0..CRITERIA {
        let column: Option<Vec<f64>> = criteria.iter().map(|row| row[i]).collect();
        let Some(column) = column else { continue };
        let denom = match how {
            CriterionNormalization::Sum => column.iter().sum::<f64>(),
            CriterionNormalization::Max => column.iter().fold(0.0_f64, |a, &b| a.max(b)),
        };
        if denom > 0.0 && denom.is_finite() {
            for (row, v) in out.iter_mut().zip(&column) {
                row[i] = v / denom;
            }
        }
    }
    out
}

/// Φ_k = Σ_i α_i Ĉ_ik (eq. 3) over normalised criteria.
///
/// Range [0, 1] with sum normalisation; **lower is better** (eq. 4).
///
/// # Errors
/// [`Error::InvalidParameter`] (field `alpha`) when α_i > 0 for a criterion
/// that was not measured (a `None` in its column), e.g. C4 with one step.
pub fn integral_scores(
    criteria: &[[Option<f64>; CRITERIA]],
    alpha: &Alpha,
    how: CriterionNormalization,
) -> Result<Vec<f64>> {
    let a = alpha.values();
    for i in 0..CRITERIA {
        if a[i] > 0.0 && criteria.iter().any(|row| row[i].is_none()) {
            let why = match i {
                3 => "C4 sensitivity needs two steps d1 < d2",
                4 => "C5 discrimination needs candidate places",
                _ => "this criterion was not measured",
            };
            return Err(Error::invalid(
                "alpha",
                alpha,
                format!("α_{} > 0 but {why}", i + 1),
            ));
        }
    }
    Ok(normalize(criteria, how)
        .iter()
        .map(|row| row.iter().zip(&a).map(|(c, w)| c * w).sum())
        .collect())
}

/// M* = argmin_k Φ_k (eq. 4): the index of the lowest score (the first of
/// equal ones), `None` for an empty list.
pub fn select(phi: &[f64]) -> Option<usize> {
    phi.iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map(|(k, _)| k)
}

/// w_k = (Φ_k + ε)^-1 / Σ_r (Φ_r + ε)^-1 (eq. 6): positive, sum to 1, the
/// largest for M*.
///
/// # Errors
/// [`Error::InvalidParameter`] for ε ≤ 0 or not finite (field `epsilon`), or
/// a negative or non-finite Φ (field `phi`).
pub fn weights(phi: &[f64], epsilon: f64) -> Result<Vec<f64>> {
    if !(epsilon.is_finite() && epsilon > 0.0) {
        return Err(Error::invalid("epsilon", epsilon, "must be finite and > 0"));
    }
    if let Some(p) = phi.iter().find(|p| !(p.is_finite() && **p >= 0.0)) {
        return Err(Error::invalid("phi", p, "scores must be finite and ≥ 0"));
    }
    let inv: Vec<f64> = phi.iter().map(|p| 1.0 / (p + epsilon)).collect();
    let total: f64 = inv.iter().sum();
    Ok(inv.iter().map(|v| v / total).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn full(rows: &[[f64; CRITERIA]]) -> Vec<[Option<f64>; CRITERIA]> {
        rows.iter().map(|r| r.map(Some)).collect()
    }

    #[test]
    fn alpha_refuses_negative_values_wrong_sums_and_wrong_counts() {
        assert!(Alpha::parse("0.25,0.25,0.25,0.25").is_ok());
        assert_eq!(Alpha::parse("paper").unwrap(), Alpha::PAPER);
        for bad in [
            "0.5,0.5,0.5,0.5",
            "-0.5,0.5,0.5,0.5",
            "1",
            "0.2,x,0.3,0.5",
            "0.2,0.2,0.2,0.2,0.1,0.1",
        ] {
            let err = Alpha::parse(bad).unwrap_err();
            assert!(
                matches!(&err, Error::InvalidParameter { field, .. } if field == "alpha"),
                "{bad}: {err}"
            );
        }
        assert!(
            Alpha::parse("0.5,0.5,0.5,0.5")
                .unwrap_err()
                .to_string()
                .contains("sum to 1")
        );
    }

    #[test]
    fn sum_normalised_columns_sum_to_one_and_max_normalised_peak_at_one() {
        let c = full(&[[1.0, 0.2, 0.5, 4.0, 0.0], [3.0, 0.6, 0.5, 1.0, 0.0]]);
        let s = normalize(&c, CriterionNormalization::Sum);
        for (a, b) in s[0].iter().zip(&s[1]).take(4) {
            assert!((a + b - 1.0).abs() < 1e-12);
        }
        assert_eq!(s[0][4] + s[1][4], 0.0, "an all-zero column stays zero");
        let m = normalize(&c, CriterionNormalization::Max);
        assert_eq!(m[1][0], 1.0);
        assert_eq!(m[0][3], 1.0);
        assert_eq!(m[0][2], 1.0);
    }

    #[test]
    fn weights_are_positive_sum_to_one_and_are_largest_for_the_selected_method() {
        let phi = [0.31, 0.12, 0.5, 0.0, 0.2];
        let w = weights(&phi, 1e-9).unwrap();
        assert!(w.iter().all(|&v| v > 0.0));
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let best = select(&phi).unwrap();
        assert_eq!(best, 3);
        let heaviest = select(&w.iter().map(|v| -v).collect::<Vec<_>>()).unwrap();
        assert_eq!(heaviest, best);
        assert!(weights(&phi, 0.0).is_err());
        assert!(weights(&[f64::NAN], 1e-9).is_err());
    }

    #[test]
    fn a_positive_alpha_on_an_unmeasured_criterion_is_refused() {
        let c = vec![[Some(1.0), Some(1.0), Some(1.0), None, None]; 2];
        let err = integral_scores(&c, &Alpha::PAPER, CriterionNormalization::Sum).unwrap_err();
        assert!(err.to_string().contains("two steps"), "{err}");
        let a = Alpha::parse("0.5,0.25,0.25,0").unwrap();
        assert!(integral_scores(&c, &a, CriterionNormalization::Sum).is_ok());
    }

    #[test]
    fn phi_is_the_alpha_weighted_sum_of_normalised_criteria() {
        let c = full(&[[1.0, 1.0, 1.0, 1.0, 1.0], [3.0, 1.0, 1.0, 1.0, 3.0]]);
        let phi = integral_scores(&c, &Alpha::PAPER, CriterionNormalization::Sum).unwrap();
        assert!((phi[0] - 0.25 * (0.25 + 0.5 + 0.5 + 0.5)).abs() < 1e-12);
        assert!((phi[1] - 0.25 * (0.75 + 0.5 + 0.5 + 0.5)).abs() < 1e-12);
    }
}
