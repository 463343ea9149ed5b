//! Adequacy profiles of a base: each checkpoint's own (from its artificial
//! families, eq. 3–6) and the global one (eq. 6 of the mean Φ_k).

use serde::{Deserialize, Serialize};

use super::BaseParams;
use crate::adequacy::{AdequacyConfig, AdequacyProfile, Alpha};
use crate::error::{Error, Result};
use crate::imagery::GrayImage;
use crate::method::{Member, Methods, PerMember};
use crate::pipeline::SignalConfig;

/// The adequacy profile stored per checkpoint and globally (JSON text): the
/// weights w_k of eq. (5), with the integral scores Φ_k (eq. 3) and M*
/// (eq. 4) they came from.
///
/// A checkpoint's profile comes from its own artificial families
/// ([`assess_checkpoint`]: [`crate::adequacy::assess`] on its reference
/// image with [`adequacy_config`], the project's α, C5 against decoy windows
/// of the same image); the global profile has w = eq. (6) of the mean Φ_k
/// over the assessed checkpoints ([`global_profile`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Weight of each member (0 for members not used).
    pub weights: PerMember<f64>,
    /// Φ_k of each member (`None` for members not used); absent for equal
    /// weights.
    #[serde(default)]
    pub phi: Option<PerMember<Option<f64>>>,
    /// M* = argmin Φ_k; absent for equal weights.
    #[serde(default)]
    pub selected: Option<Member>,
    /// Whether the weights were measured (`false`: equal weights, e.g. the
    /// assessment failed on a degenerate family).
    #[serde(default)]
    pub assessed: bool,
}

impl Profile {
    /// Equal weights over `members` (not assessed).
    pub fn equal(members: &[Member]) -> Profile {
        let w = 1.0 / members.len().max(1) as f64;
        Profile {
            weights: PerMember::from_fn(|m| if members.contains(&m) { w } else { 0.0 }),
            phi: None,
            selected: None,
            assessed: false,
        }
    }

    /// The profile of an assessment: w_k and Φ_k of its rows.
    pub fn from_adequacy(a: &AdequacyProfile) -> Profile {
        Profile {
            weights: PerMember::from_fn(|m| a.row(m).map_or(0.0, |r| r.weight)),
            phi: Some(PerMember::from_fn(|m| a.row(m).map(|r| r.phi))),
            selected: Some(a.selected),
            assessed: true,
        }
    }

    /// The profile as JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Parses JSON text.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the text is not a profile.
    pub fn from_json(text: &str) -> Result<Profile> {
        serde_json::from_str(text)
            .map_err(|e| Error::invalid("profile", text, format!("not a profile: {e}")))
    }
}

/// The adequacy settings of a base's profiles: the project's defaults
/// ([`AdequacyConfig::default`]: shift families along x, n = 5,
/// α = [`Alpha::PROJECT`], C5 against decoy windows) over the base's
/// methods, with steps h and 2h where h is one structural pixel of the
/// family's own signal: h = f·(R − 4·n·h)/N for a reference of R px,
/// working-area fraction f and window N, so h = f·R/(N + 4·n·f), rounded,
/// at least 1 px (2 and 4 px on the Atlanta base, 132 px; 10 and 20 px
/// on a 0.1 m/px map of the same ground). A family in pixels of the map
/// would shift a fine map's signal by a fraction of a sample and a coarse
/// one's by several.
pub fn adequacy_config(params: &BaseParams) -> AdequacyConfig {
    let mut config = AdequacyConfig {
        methods: params.methods.clone(),
        representations: params.representations.clone(),
        orientation_methods: params.orientation_methods.clone(),
        alpha: Alpha::PROJECT,
        ..AdequacyConfig::default()
    };
    let f = params.signal.working_area.fraction;
    let n = config.n as f64;
    let h = (f * params.reference_px() as f64 / (params.window_px() as f64 + 4.0 * n * f))
        .round()
        .max(1.0);
    config.steps = vec![h, 2.0 * h];
    config
}

/// A checkpoint's own adequacy profile: [`crate::adequacy::assess`] of its
/// reference image (the landscape at the checkpoint, base GSD) through the
/// base's pipeline (its working area and N, no geometric correction) with
/// [`adequacy_config`]. A landscape whose family is degenerate (the
/// assessment fails) gets equal weights, marked not assessed.
pub fn assess_checkpoint(reference: &GrayImage, params: &BaseParams, methods: &Methods) -> Profile {
    assess_checkpoint_with(reference, &[], params, methods)
}

/// [`assess_checkpoint`] with the band-swap members of `appearance` (the
/// same ground cut from the base's appearance maps,
/// [`crate::adequacy::assess_with_appearance`]).
pub fn assess_checkpoint_with(
    reference: &GrayImage,
    appearance: &[GrayImage],
    params: &BaseParams,
    methods: &Methods,
) -> Profile {
    let signal = SignalConfig {
        gsd_m: None,
        ..params.signal.clone()
    };
    let config = adequacy_config(params);
    match crate::adequacy::assess_with_appearance(reference, appearance, &signal, methods, &config)
    {
        Ok(a) => Profile::from_adequacy(&a),
        Err(_) => Profile::equal(&params.members()),
    }
}

/// The global profile of a base: w = eq. (6) of the mean Φ_k over the
/// assessed checkpoint profiles (as `terranav identify`'s global weights);
/// equal weights when none is assessed.
pub fn global_profile(params: &BaseParams, profiles: &[Profile]) -> Profile {
    let members = params.members();
    let assessed: Vec<&PerMember<Option<f64>>> = profiles
        .iter()
        .filter(|p| p.assessed)
        .filter_map(|p| p.phi.as_ref())
        .collect();
    if assessed.is_empty() {
        return Profile::equal(&members);
    }
    let mean: Vec<f64> = members
        .iter()
        .map(|&m| {
            assessed
                .iter()
                .map(|phi| phi.get(m).unwrap_or(f64::NAN))
                .sum::<f64>()
                / assessed.len() as f64
        })
        .collect();
    let Ok(w) = crate::adequacy::weights(&mean, crate::adequacy::DEFAULT_EPSILON) else {
        return Profile::equal(&members);
    };
    let selected = crate::adequacy::select(&mean).map(|k| members[k]);
    let at = |v: &[f64], m: Member| members.iter().position(|&x| x == m).map(|k| v[k]);
    Profile {
        weights: PerMember::from_fn(|m| at(&w, m).unwrap_or(0.0)),
        phi: Some(PerMember::from_fn(|m| at(&mean, m))),
        selected,
        assessed: true,
    }
}
