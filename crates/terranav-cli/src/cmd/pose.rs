//! `--heading-sigma-deg` and `--altitude-sigma`: the uncertainty of the
//! reported pose that the recognition searches over (docs/design.md §10).

use anyhow::bail;
use terranav::localization::{
    DEFAULT_ALTITUDE_SIGMA, DEFAULT_HEADING_SIGMA_DEG, MAX_ALTITUDE_SIGMA, MAX_HEADING_SIGMA_DEG,
    PoseUncertainty,
};

/// The pose uncertainty flags of `locate`, `eval` and `run`.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct PoseArgs {
    /// σ of the reported heading, degrees: recognition tries rotations over
    /// ±3σ and reports the heading correction it finds (0 trusts the
    /// heading; at most 45).
    #[arg(long, value_name = "DEG", default_value_t = DEFAULT_HEADING_SIGMA_DEG, allow_hyphen_values = true)]
    pub heading_sigma_deg: f64,
    /// σ of the reported altitude above ground, as a fraction (0.05 = 5 %):
    /// recognition tries scales over ±3σ (0 trusts the altitude; at most
    /// 0.25).
    #[arg(long, value_name = "F", default_value_t = DEFAULT_ALTITUDE_SIGMA, allow_hyphen_values = true)]
    pub altitude_sigma: f64,
}

impl PoseArgs {
    /// The validated uncertainty.
    ///
    /// # Errors
    /// A message naming the flag for a negative, non-finite or too large σ.
    pub fn uncertainty(&self) -> anyhow::Result<PoseUncertainty> {
        let h = self.heading_sigma_deg;
        if !(h.is_finite() && (0.0..=MAX_HEADING_SIGMA_DEG).contains(&h)) {
            bail!("--heading-sigma-deg {h}: must be a σ in 0..={MAX_HEADING_SIGMA_DEG} degrees");
        }
        let a = self.altitude_sigma;
        if !(a.is_finite() && (0.0..=MAX_ALTITUDE_SIGMA).contains(&a)) {
            bail!(
                "--altitude-sigma {a}: must be a σ in 0..={MAX_ALTITUDE_SIGMA} (a fraction of the altitude)"
            );
        }
        Ok(PoseUncertainty {
            heading_sigma_deg: h,
            altitude_sigma: a,
        })
    }
}
