//! Building a base in memory: each checkpoint's structural and fine images
//! cut from the map, its adequacy profile, the per-method scales and the
//! global profile.

use super::{
    BaseParams, FineImage, Profile, ReferenceBase, ReferenceCheckpoint, assess_checkpoint,
    global_profile,
};
use crate::error::{Error, Result};
use crate::imagery::{
    AreaShape, GrayImage, Representation, WorkingArea, orientation_image, structural_image, window,
    window_channels,
};
use crate::io::map::Map;
use crate::io::route::Checkpoint;
use crate::method::{Features, Methods, PerMember};
use crate::pipeline::SignalConfig;
use crate::signal::Signal;

impl ReferenceBase {
    /// Builds a base in memory from `map` at `checkpoints`: for each, the
    /// north-up reference cut at the base GSD
    /// ([`BaseParams::reference_px`] square), its structural and fine
    /// images ([`ReferenceBase::reference_checkpoint`]) and its own
    /// adequacy profile ([`assess_checkpoint`]), in parallel over
    /// checkpoints; then the per-method scales and the global profile
    /// ([`global_profile`]). `progress(done, total)` is called after each
    /// block of checkpoints.
    ///
    /// # Errors
    /// Invalid `params`; [`Error::InvalidParameter`] for no checkpoints;
    /// [`Error::OutsideMap`] when a reference footprint leaves the map;
    /// [`Error::FlatTerrain`] for a featureless checkpoint.
    pub fn build(
        map: &Map,
        checkpoints: &[Checkpoint],
        params: &BaseParams,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<ReferenceBase> {
        params.validate()?;
        if checkpoints.is_empty() {
            return Err(Error::invalid("route", "[]", "has no checkpoints"));
        }
        let methods = Methods::new(&params.method_config)?;
        let side_px = params.reference_px();
        let side_m = side_px as f64 * params.gsd_m();
        use rayon::prelude::*;
        let mut out = Vec::with_capacity(checkpoints.len());
        for block in checkpoints.chunks(32) {
            let made: Vec<ReferenceCheckpoint> = block
                .par_iter()
                .map(|cp| {
                    let reference =
                        map.cut_north_up((cp.x_m, cp.y_m), (side_m, side_m), (side_px, side_px))?;
                    let mut rc = Self::reference_checkpoint(*cp, &reference, params)?;
                    rc.profile = assess_checkpoint(&reference, params, &methods).to_json();
                    Ok(rc)
                })
                .collect::<Result<_>>()?;
            out.extend(made);
            progress(out.len(), checkpoints.len());
        }
        Self::from_checkpoints(params.clone(), out, &methods)
    }

    /// One checkpoint from its reference image (the ground of the
    /// structural image, north up, [`BaseParams::reference_px`] square at
    /// the base GSD): the M×M structural image and the fine image
    /// ([`BaseParams::fine_px`] square), both area averages of it through
    /// the base's pipeline (no geometric correction); equal-weight profile.
    ///
    /// # Errors
    /// [`Error::FlatTerrain`] for a featureless image (or a flat centred
    /// window); a wrong image size is [`Error::LengthMismatch`].
    pub fn reference_checkpoint(
        checkpoint: Checkpoint,
        reference: &GrayImage,
        params: &BaseParams,
    ) -> Result<ReferenceCheckpoint> {
        let side = params.reference_px();
        if reference.width() != side || reference.height() != side {
            return Err(Error::LengthMismatch {
                reference: side * side,
                observed: reference.width() * reference.height(),
            });
        }
        let whole = |size: usize| SignalConfig {
            gsd_m: None,
            size,
            working_area: WorkingArea {
                shape: AreaShape::Square,
                fraction: 1.0,
            },
            ..params.signal.clone()
        };
        let structural = structural_image(reference, &whole(params.structural_px()), None)?;
        let r = params.search_radius_px();
        if window(&structural, r, r, params.window_px()).is_none() {
            return Err(Error::FlatTerrain { std_dev: 0.0 });
        }
        let fine = structural_image(reference, &whole(params.fine_px()), None)?;
        let orientation = if params.uses_orientation() {
            let twice = structural_image(reference, &whole(2 * params.structural_px()), None)?;
            Some(orientation_image(&twice)?)
        } else {
            None
        };
        Ok(ReferenceCheckpoint::new(
            checkpoint,
            structural,
            orientation,
            FineImage::quantize(&fine)?,
            Profile::equal(&params.members()).to_json(),
        ))
    }

    /// Assembles a base and computes its per-method scales: the median of
    /// D_k between the centred windows of checkpoints i and i + ⌈K/2⌉ (a
    /// deterministic set of K distinct pairs); 1 where undefined. The global
    /// profile is [`global_profile`] of the checkpoints' profiles.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for no checkpoints; [`Error::FlatTerrain`]
    /// for a checkpoint whose centred window is flat.
    pub fn from_checkpoints(
        params: BaseParams,
        checkpoints: Vec<ReferenceCheckpoint>,
        methods: &Methods,
    ) -> Result<ReferenceBase> {
        if checkpoints.is_empty() {
            return Err(Error::invalid("route", "[]", "has no checkpoints"));
        }
        let centred: Vec<Vec<Features>> = checkpoints
            .iter()
            .map(|c| centred_features(c, &params, methods))
            .collect::<Result<_>>()?;
        let k = checkpoints.len();
        let mut scales = PerMember::from_fn(|_| 1.0);
        for (mi, m) in params.members().into_iter().enumerate() {
            let mut d: Vec<f64> = Vec::new(); // distances between centred windows
            for i in 0..k {
                for step in [k.div_ceil(2), 1] {
                    let j = (i + step) % k;
                    if j != i {
                        let method = methods.get(m.method);
                        d.push(method.distance(&centred[i][mi], &centred[j][mi]));
                    }
                }
            }
            let med = crate::recognition::median(&d);
            if med.is_finite() && med > 0.0 {
                *scales.get_mut(m) = med;
            }
        }
        let profiles: Vec<Profile> = checkpoints
            .iter()
            .map(|c| Profile::from_json(&c.profile))
            .collect::<Result<_>>()?;
        let global_profile = global_profile(&params, &profiles).to_json();
        Ok(ReferenceBase {
            params,
            checkpoints,
            scales,
            global_profile,
            source: None,
        })
    }
}

/// Prepared features of a checkpoint's centred N×N windows, per member in
/// [`BaseParams::members`] order.
///
/// # Errors
/// [`Error::FlatTerrain`] for a flat window.
pub fn centred_features(
    checkpoint: &ReferenceCheckpoint,
    params: &BaseParams,
    methods: &Methods,
) -> Result<Vec<Features>> {
    let r = params.search_radius_px();
    let n = params.window_px();
    let brightness = window_channels(&checkpoint.structural, 1, r, r, n);
    let orientation = checkpoint
        .orientation
        .as_ref()
        .and_then(|o| window_channels(o, 3, r, r, n));
    params
        .members()
        .into_iter()
        .map(|k| {
            let centre = match k.representation {
                Representation::Brightness => brightness.as_ref(),
                Representation::Orientation => orientation.as_ref(),
            }
            .ok_or(Error::FlatTerrain { std_dev: 0.0 })?;
            let op = *params.signal.linearization.get(k.method);
            let signal = Signal::linearize_channels(centre, k.representation.channels(), op);
            Ok(methods.get(k.method).prepare(&signal))
        })
        .collect()
}
