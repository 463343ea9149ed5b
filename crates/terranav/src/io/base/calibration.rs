//! The reliability threshold calibrated on decoys (docs/design.md §10,
//! issue 11): κ of non-matches measured on the map itself, the threshold
//! set for a stated false-fix rate, stored in the base.
//!
//! A **decoy** is a frame cut from an off-checkpoint place of the map (1.5
//! footprints or more from every checkpoint), so any fix it gives is wrong;
//! where the route covers the map, from anywhere, searched with the
//! checkpoints within 1.5 footprints of it held out
//! ([`crate::eval::DecoyPlaces`]), so again any fix is wrong.
//! The recogniser localises each (half of them with a texture class folded,
//! the appearance change of a band or season); a decoy the consistency
//! check rejects is never accepted, whatever κ. The decoy threshold is the
//! smallest κ that accepts at most ⌊rate · n⌋ of the n decoys; the stored
//! threshold is the larger of it and a floor (the library default), so
//! calibration only ever makes a base stricter. The false-fix rate is
//! estimated from the decoys with its Clopper–Pearson 95 % interval.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Decoys drawn by `terranav base build` by default.
pub const DEFAULT_DECOYS: usize = 300;

/// Stated false-fix rate of the calibrated threshold by default: 1 % of
/// off-route frames.
pub const DEFAULT_FALSE_FIX_RATE: f64 = 0.01;

/// Most decoys a calibration may hold (a bound on what a base stores).
pub const MAX_DECOYS: usize = 20_000;

/// A base's calibrated reliability threshold (stored as JSON in
/// `meta.calibration`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// The stated false-fix rate (share of decoys accepted), in (0, 1).
    pub false_fix_rate: f64,
    /// The floor the threshold never goes below.
    pub floor: f64,
    /// Seed of the decoy draw.
    pub seed: u64,
    /// κ of each decoy the consistency check passed, in draw order.
    pub kappas: Vec<f64>,
    /// Decoys the consistency check rejected (never accepted).
    pub inconsistent: usize,
    /// The smallest κ accepting at most ⌊rate · n⌋ decoys.
    pub decoy_threshold: f64,
    /// The threshold used: max(decoy threshold, floor).
    pub threshold: f64,
    /// Where the decoys were cut (off-route, or with their neighbours held
    /// out; absent in bases written before it: off-route).
    #[serde(default)]
    pub places: crate::eval::DecoyPlaces,
}

impl Calibration {
    /// The calibration of decoy outcomes: `Some(κ)` for a decoy whose
    /// members agree, `None` for one the consistency check rejects.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for no decoy, more than [`MAX_DECOYS`],
    /// a rate outside (0, 1), a floor outside [0, 1] or a κ outside [0, 1].
    pub fn from_decoys(
        decoys: &[Option<f64>],
        false_fix_rate: f64,
        floor: f64,
        seed: u64,
    ) -> Result<Calibration> {
        let kappas: Vec<f64> = decoys.iter().flatten().copied().collect();
        let decoy_threshold = decoy_threshold(&kappas, decoys.len(), false_fix_rate);
        let c = Calibration {
            false_fix_rate,
            floor,
            seed,
            decoy_threshold,
            threshold: decoy_threshold.max(floor),
            inconsistent: decoys.len() - kappas.len(),
            kappas,
            places: crate::eval::DecoyPlaces::OffRoute,
        };
        c.validate()?;
        Ok(c)
    }

    /// Checks the fields (after reading a base).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let n = self.decoys();
        if n == 0 || n > MAX_DECOYS {
            return Err(Error::invalid(
                "decoys",
                n,
                format!("must be 1..={MAX_DECOYS}"),
            ));
        }
        if !(self.false_fix_rate > 0.0 && self.false_fix_rate < 1.0) {
            return Err(Error::invalid(
                "false-fix-rate",
                self.false_fix_rate,
                "must be in (0, 1)",
            ));
        }
        for (name, v) in [
            ("floor", self.floor),
            ("decoy_threshold", self.decoy_threshold),
            ("threshold", self.threshold),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::invalid(name, v, "must be in [0, 1]"));
            }
        }
        if self.threshold != self.decoy_threshold.max(self.floor) {
            return Err(Error::invalid(
                "threshold",
                self.threshold,
                "must be max(decoy_threshold, floor)",
            ));
        }
        if let Some(k) = self.kappas.iter().find(|k| !(0.0..=1.0).contains(*k)) {
            return Err(Error::invalid("kappas", k, "must be in [0, 1]"));
        }
        Ok(())
    }

    /// Decoys drawn (consistent and not).
    pub fn decoys(&self) -> usize {
        self.kappas.len() + self.inconsistent
    }

    /// Decoys accepted at κ ≥ `threshold`.
    pub fn accepted_at(&self, threshold: f64) -> usize {
        self.kappas.iter().filter(|&&k| k >= threshold).count()
    }

    /// The decoys' false-fix rate at the stored threshold with its
    /// Clopper–Pearson 95 % interval: (estimate, low, high).
    pub fn rate_interval(&self) -> (f64, f64, f64) {
        let (k, n) = (self.accepted_at(self.threshold), self.decoys());
        let (lo, hi) = clopper_pearson(k, n, 0.05);
        (k as f64 / n as f64, lo, hi)
    }
}

impl super::ReferenceBase {
    /// The threshold calibrated on decoys, when the base has one (the
    /// commands use it unless `--min-reliability` is given).
    pub fn calibrated_threshold(&self) -> Option<f64> {
        self.calibration.as_ref().map(|c| c.threshold)
    }
}

/// The smallest κ threshold t (of the observed values, or 0) with at most
/// ⌊rate · n⌋ of `kappas` at κ ≥ t, `n` decoys in all.
fn decoy_threshold(kappas: &[f64], n: usize, rate: f64) -> f64 {
    let allowed = (rate * n as f64).floor() as usize;
    let mut sorted = kappas.to_vec();
    sorted.sort_by(|a, b| b.total_cmp(a));
    match sorted.get(allowed) {
        // Above the (allowed + 1)-th largest, and above its ties.
        Some(&k) => k.next_up().min(1.0),
        None => 0.0,
    }
}

/// P(X ≤ k) for X ~ Binomial(n, p).
fn binomial_cdf(k: usize, n: usize, p: f64) -> f64 {
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return if k >= n { 1.0 } else { 0.0 };
    }
    // pmf(i) in logs, summed from i = 0.
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut log_pmf = n as f64 * lq;
    let mut sum = log_pmf.exp();
    for i in 0..k.min(n) {
        log_pmf += ((n - i) as f64 / (i + 1) as f64).ln() + lp - lq;
        sum += log_pmf.exp();
    }
    sum.min(1.0)
}

/// The Clopper–Pearson (exact) 1 − α interval of a binomial proportion k/n.
pub fn clopper_pearson(k: usize, n: usize, alpha: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    // Both ends by bisection on the monotone binomial tails.
    let solve = |f: &dyn Fn(f64) -> bool| {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    };
    let low = if k == 0 {
        0.0
    } else {
        // P(X ≥ k; p) = α/2.
        solve(&|p| 1.0 - binomial_cdf(k - 1, n, p) < alpha / 2.0)
    };
    let high = if k >= n {
        1.0
    } else {
        // P(X ≤ k; p) = α/2.
        solve(&|p| binomial_cdf(k, n, p) > alpha / 2.0)
    };
    (low, high)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threshold_accepts_at_most_the_stated_share() {
        // 100 decoys, κ = 0.00, 0.01, …, 0.99; 2 % allowed → 2 accepted.
        let d: Vec<Option<f64>> = (0..100).map(|i| Some(i as f64 / 100.0)).collect();
        let c = Calibration::from_decoys(&d, 0.02, 0.0, 1).unwrap();
        assert_eq!(c.accepted_at(c.threshold), 2);
        assert!(c.threshold > 0.97 && c.threshold <= 0.98);
        // Ties at the cut are all left out.
        let d = vec![Some(0.5); 10];
        let c = Calibration::from_decoys(&d, 0.05, 0.0, 1).unwrap();
        assert_eq!(c.accepted_at(c.threshold), 0);
        // Inconsistent decoys count in n but are never accepted.
        let mut d: Vec<Option<f64>> = vec![None; 90];
        d.extend((0..10).map(|i| Some(0.3 + i as f64 / 100.0)));
        let c = Calibration::from_decoys(&d, 0.1, 0.0, 1).unwrap();
        assert_eq!(c.decoy_threshold, 0.0);
        assert_eq!(c.decoys(), 100);
        // The floor wins when higher.
        let c = Calibration::from_decoys(&d, 0.1, 0.15, 1).unwrap();
        assert_eq!(c.threshold, 0.15);
    }

    #[test]
    fn clopper_pearson_matches_scipy() {
        // scipy.stats.binomtest(k, n).proportion_ci(method="exact"), by
        // scripts/golden/clopper_pearson.py (scipy 1.16.3).
        let cases = [
            (0, 100, 0.0, 0.036_216_7),
            (3, 300, 0.002_067_0, 0.028_944_5),
            (50, 100, 0.398_321_1, 0.601_678_9),
        ];
        for (k, n, lo, hi) in cases {
            let (a, b) = clopper_pearson(k, n, 0.05);
            assert!((a - lo).abs() < 1e-6, "{k}/{n}: low {a} vs {lo}");
            assert!((b - hi).abs() < 1e-6, "{k}/{n}: high {b} vs {hi}");
        }
    }

    #[test]
    fn bad_values_are_refused() {
        let d = vec![Some(0.2); 5];
        assert!(Calibration::from_decoys(&d, 0.0, 0.1, 1).is_err());
        assert!(Calibration::from_decoys(&d, f64::NAN, 0.1, 1).is_err());
        assert!(Calibration::from_decoys(&[], 0.01, 0.1, 1).is_err());
        assert!(Calibration::from_decoys(&[Some(1.5)], 0.01, 0.1, 1).is_err());
    }
}
