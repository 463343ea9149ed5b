//! Building a base in memory: each checkpoint's structural and fine images
//! cut from the map (or made from a preliminary flight's frames), its
//! adequacy profile, the per-method scales and the global profile.

use super::{
    BaseParams, FineImage, Profile, ReferenceBase, ReferenceCheckpoint, assess_checkpoint,
    assess_checkpoint_with, global_profile,
};
use crate::error::{Error, Result};
use crate::imagery::{
    AreaShape, GrayImage, Representation, ViewGeometry, WorkingArea, orientation_image,
    structural_image, window, window_channels,
};
use crate::io::footprint::frame_pixel_of_ground;
use crate::io::map::Map;
use crate::io::route::{Checkpoint, FlightFrame};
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
    /// `params.source.names`, when not empty, names the checkpoints (one
    /// per checkpoint, in order) in errors and in the base.
    ///
    /// # Errors
    /// Invalid `params`; [`Error::InvalidParameter`] for no checkpoints or
    /// a names list of another length; [`Error::OutsideMap`] naming the
    /// checkpoint whose reference footprint leaves the map;
    /// [`Error::InvalidParameter`] naming the checkpoint whose reference
    /// footprint holds nodata (nodata is never terrain); the errors of
    /// reading the map; [`Error::FlatTerrain`] for a featureless
    /// checkpoint.
    pub fn build(
        map: &Map,
        checkpoints: &[Checkpoint],
        params: &BaseParams,
        progress: impl FnMut(usize, usize),
    ) -> Result<ReferenceBase> {
        Self::build_with_appearance(map, &[], checkpoints, params, progress)
    }

    /// [`ReferenceBase::build`] with **appearance maps**: other images of
    /// the same ground (another band of the map, another sensor or date,
    /// co-registered with `map`), from which each checkpoint's reference
    /// footprint is cut too and enters its adequacy families as a band
    /// swap ([`assess_checkpoint_with`]: one more C5 member each). The
    /// references themselves come from `map` alone.
    ///
    /// # Errors
    /// As [`ReferenceBase::build`], the footprint errors naming the
    /// appearance map's file.
    pub fn build_with_appearance(
        map: &Map,
        appearance: &[Map],
        checkpoints: &[Checkpoint],
        params: &BaseParams,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<ReferenceBase> {
        params.validate()?;
        if checkpoints.is_empty() {
            return Err(Error::invalid("route", "[]", "has no checkpoints"));
        }
        check_names(params, checkpoints.len())?;
        let methods = Methods::new(&params.method_config)?;
        let side_px = params.reference_px();
        let side_m = side_px as f64 * params.gsd_m();
        use rayon::prelude::*;
        let mut out = Vec::with_capacity(checkpoints.len());
        for block in checkpoints.chunks(32) {
            let made: Vec<ReferenceCheckpoint> = block
                .par_iter()
                .map(|cp| {
                    let reference = map
                        .cut_north_up((cp.x_m, cp.y_m), (side_m, side_m), (side_px, side_px))
                        .map_err(|e| name_error(e, params, cp, side_m))?;
                    let mut rc = Self::reference_checkpoint(*cp, &reference, params)?;
                    let others = appearance
                        .iter()
                        .map(|a| {
                            crate::io::map::co_registered(map, a, cp.x_m, cp.y_m)
                                .and_then(|at| {
                                    a.cut_north_up(at, (side_m, side_m), (side_px, side_px))
                                })
                                .map_err(|e| name_error(e, params, cp, side_m))
                                .map_err(|e| {
                                    Error::invalid(
                                        "appearance map",
                                        a.path().display(),
                                        e.to_string(),
                                    )
                                })
                        })
                        .collect::<Result<Vec<_>>>()?;
                    rc.profile =
                        assess_checkpoint_with(&reference, &others, params, &methods).to_json();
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
            calibration: None,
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

/// The checkpoint's label in messages: `checkpoint 3` or `checkpoint 3
/// "bridge"`.
pub(super) fn label(params: &BaseParams, cp: &Checkpoint) -> String {
    match params.source.names.get(cp.seq).filter(|n| !n.is_empty()) {
        Some(name) => format!("checkpoint {} {name:?}", cp.seq),
        None => format!("checkpoint {}", cp.seq),
    }
}

/// A names list must be empty or name every checkpoint.
fn check_names(params: &BaseParams, n: usize) -> Result<()> {
    let names = params.source.names.len();
    if names != 0 && names != n {
        return Err(Error::invalid(
            "source.names",
            names,
            format!("must be empty or name each of the {n} checkpoints"),
        ));
    }
    Ok(())
}

/// A cut's error with the checkpoint it was for.
fn name_error(e: Error, params: &BaseParams, cp: &Checkpoint, side_m: f64) -> Error {
    match e {
        Error::OutsideMap {
            map,
            x_m,
            y_m,
            bounds_m,
            ..
        } => Error::OutsideMap {
            map,
            what: format!(
                "reference footprint ({side_m:.1} m square) of {}",
                label(params, cp)
            ),
            x_m,
            y_m,
            bounds_m,
        },
        e @ Error::NoData { .. } => Error::invalid(
            label(params, cp),
            format!("({:.2}, {:.2}) m", cp.x_m, cp.y_m),
            format!("refused, its reference footprint holds nodata (never terrain): {e}"),
        ),
        e => e,
    }
}

/// The rules by which frames of the preliminary flight are skipped
/// ([`ReferenceBase::from_frames`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlightRules {
    /// A frame closer than this (straight line, metres) to a frame already
    /// kept is skipped.
    pub min_separation_m: f64,
    /// A frame whose sharpness (the mean squared Laplacian over the
    /// variance) is below this fraction of the flight's median sharpness
    /// is skipped as blurred.
    pub blur_ratio: f64,
}

impl FlightRules {
    /// The default rules for a base: frames closer than the offset search
    /// range (2R structural pixels, where two references overlap within
    /// the search) are skipped, and those below half the median sharpness.
    pub fn for_params(params: &BaseParams) -> FlightRules {
        FlightRules {
            min_separation_m: 2.0 * params.search_radius_px() as f64 * params.window_pixel_m(),
            blur_ratio: DEFAULT_BLUR_RATIO,
        }
    }
}

/// Default [`FlightRules::blur_ratio`].
pub const DEFAULT_BLUR_RATIO: f64 = 0.5;

/// Why a frame of the preliminary flight is not a checkpoint.
#[derive(Clone, Debug, PartialEq)]
pub enum SkipReason {
    /// Its corrected view does not cover the reference extent (fly higher,
    /// or a smaller search range).
    Uncovered {
        /// The extent needed, metres square.
        extent_m: f64,
    },
    /// Its image could not be read.
    Unreadable(String),
    /// Flat terrain: no structure to recognise.
    Flat(String),
    /// Blurred: sharpness below the rule.
    Blurred {
        /// Its sharpness.
        sharpness: f64,
        /// The flight's median.
        median: f64,
        /// The rule's fraction.
        ratio: f64,
    },
    /// Too close to a frame already kept.
    TooClose {
        /// Index (in the flight) of that frame.
        to: usize,
        /// The distance, metres.
        distance_m: f64,
        /// The rule, metres.
        min_m: f64,
    },
}

impl std::fmt::Display for SkipReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SkipReason::Uncovered { extent_m } => write!(
                f,
                "its corrected view does not cover the {extent_m:.1} m square of a reference (fly the preliminary flight higher than the base altitude, or use a smaller --search-fraction)"
            ),
            SkipReason::Unreadable(e) => write!(f, "unreadable: {e}"),
            SkipReason::Flat(e) => write!(f, "flat: {e}"),
            SkipReason::Blurred {
                sharpness,
                median,
                ratio,
            } => write!(
                f,
                "blurred: sharpness {sharpness:.3} < {ratio} × the flight's median {median:.3}"
            ),
            SkipReason::TooClose {
                to,
                distance_m,
                min_m,
            } => write!(
                f,
                "too close: {distance_m:.1} m from kept frame #{to} (< {min_m:.1} m)"
            ),
        }
    }
}

/// A frame of the flight that is not a checkpoint, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedFrame {
    /// Index in the flight.
    pub index: usize,
    /// Why.
    pub reason: SkipReason,
}

/// A base made from the preliminary flight, and the frames it skipped.
#[derive(Clone, Debug)]
pub struct FlightBase {
    /// The base.
    pub base: ReferenceBase,
    /// For each kept checkpoint (in order), its index in the flight.
    pub kept: Vec<usize>,
    /// The frames skipped, in flight order.
    pub skipped: Vec<SkippedFrame>,
}

impl ReferenceBase {
    /// A base whose references are the preliminary flight's own frames
    /// (paper §3.6), so no map is needed: each frame goes through the same
    /// geometric correction as a live frame
    /// ([`crate::localization::Recognizer::query`]): `structural_image`
    /// with its view (its heading, roll and pitch, the altitude z_m above
    /// the flat ground, the base's field of view), over the ground a
    /// map-built checkpoint covers (the [`BaseParams::reference_px`] square
    /// at the base GSD, centred on the frame's nadir point, north up): the
    /// M×M structural image, the fine image, and the reference image of
    /// its adequacy profile.
    ///
    /// `load` reads a frame's grey levels (with the base's band and
    /// stretch); frames are read twice (once for the rules, once for the
    /// kept ones), so the flight is never held in memory. Frames are
    /// skipped by rule, in this order ([`SkippedFrame`]): unreadable; its
    /// corrected view does not cover the reference square (checked on the
    /// square's corners, exact for the convex footprint of a pinhole
    /// camera over flat ground); flat (no contrast); blurred (sharpness,
    /// the mean squared discrete Laplacian over the variance of the
    /// frame's pixels in the region used, below `rules.blur_ratio` × the
    /// median of the remaining frames); too close (nearer than `rules.min_separation_m` to a frame
    /// kept before it, in flight order). The kept frames become checkpoints
    /// 0, 1, … with the frame's position, height and heading, named by the
    /// frame's file name; `distance_m` is the straight-line distance along
    /// them. `params.source` gets kind flight and the names.
    ///
    /// # Errors
    /// Invalid `params`; [`Error::InvalidParameter`] naming the frame and
    /// its line for a view out of range (height ≤ 0, |roll| or |pitch|
    /// over 45°), and when no frame is kept (listing why the first was
    /// skipped).
    pub fn from_frames(
        frames: &[FlightFrame],
        load: impl Fn(&FlightFrame) -> Result<GrayImage> + Sync,
        params: &BaseParams,
        rules: &FlightRules,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<FlightBase> {
        use rayon::prelude::*;
        params.validate()?;
        let methods = Methods::new(&params.method_config)?;
        let views: Vec<ViewGeometry> = frames
            .iter()
            .map(|f| flight_view(f, params))
            .collect::<Result<_>>()?;
        let extent_m = params.reference_px() as f64 * params.gsd_m();
        // Pass 1: read each frame for coverage, flatness and sharpness.
        let measured: Vec<std::result::Result<f64, SkipReason>> = frames
            .par_iter()
            .zip(&views)
            .map(|(f, v)| {
                let frame = load(f).map_err(|e| SkipReason::Unreadable(e.to_string()))?;
                let bbox = covered_box(v, (frame.width(), frame.height()), extent_m)
                    .ok_or(SkipReason::Uncovered { extent_m })?;
                sharpness(&frame, bbox).ok_or_else(|| {
                    SkipReason::Flat(Error::FlatTerrain { std_dev: 0.0 }.to_string())
                })
            })
            .collect();
        let mut skipped = Vec::new();
        let mut candidates = Vec::new();
        for (i, m) in measured.into_iter().enumerate() {
            match m {
                Ok(s) => candidates.push((i, s)),
                Err(reason) => skipped.push(SkippedFrame { index: i, reason }),
            }
        }
        let mut values: Vec<f64> = candidates.iter().map(|c| c.1).collect();
        values.sort_by(f64::total_cmp);
        let median = values.get(values.len() / 2).copied().unwrap_or(0.0);
        let mut kept: Vec<usize> = Vec::new();
        for (i, s) in candidates {
            if s < rules.blur_ratio * median {
                let reason = SkipReason::Blurred {
                    sharpness: s,
                    median,
                    ratio: rules.blur_ratio,
                };
                skipped.push(SkippedFrame { index: i, reason });
                continue;
            }
            let near = kept
                .iter()
                .map(|&k| {
                    (
                        k,
                        (frames[k].x_m - frames[i].x_m).hypot(frames[k].y_m - frames[i].y_m),
                    )
                })
                .find(|&(_, d)| d < rules.min_separation_m);
            match near {
                Some((k, d)) => skipped.push(SkippedFrame {
                    index: i,
                    reason: SkipReason::TooClose {
                        to: k,
                        distance_m: d,
                        min_m: rules.min_separation_m,
                    },
                }),
                None => kept.push(i),
            }
        }
        // Pass 2: the references of the kept frames.
        let mut params = params.clone();
        params.source.kind = super::SourceKind::Flight;
        params.source.names = kept
            .iter()
            .map(|&i| {
                frames[i]
                    .image
                    .file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().into_owned())
            })
            .collect();
        let mut checkpoints = Vec::with_capacity(kept.len());
        let mut along = 0.0;
        for (seq, &i) in kept.iter().enumerate() {
            if seq > 0 {
                let p = &frames[kept[seq - 1]];
                along += (frames[i].x_m - p.x_m).hypot(frames[i].y_m - p.y_m);
            }
            let f = &frames[i];
            checkpoints.push(Checkpoint {
                seq,
                x_m: f.x_m,
                y_m: f.y_m,
                z_m: f.z_m,
                heading_deg: f.heading_deg.rem_euclid(360.0) % 360.0,
                distance_m: along,
            });
        }
        let mut made: Vec<std::result::Result<ReferenceCheckpoint, SkippedFrame>> = Vec::new();
        for block in kept.chunks(32).zip(checkpoints.chunks(32)) {
            let part: Vec<_> = block
                .0
                .par_iter()
                .zip(block.1)
                .map(|(&i, cp)| {
                    let skip = |reason| SkippedFrame { index: i, reason };
                    let frame = load(&frames[i])
                        .map_err(|e| skip(SkipReason::Unreadable(e.to_string())))?;
                    flight_checkpoint(*cp, &frame, &views[i], &params, &methods)
                        .map_err(|e| skip(SkipReason::Flat(e.to_string())))
                })
                .collect();
            made.extend(part);
            progress(made.len(), kept.len());
        }
        // A kept frame that fails now (a flat centred window) is skipped
        // too; the rest are renumbered.
        let mut out = Vec::new();
        let mut names = Vec::new();
        let mut kept_ok = Vec::new();
        for (k, m) in made.into_iter().enumerate() {
            match m {
                Ok(mut rc) => {
                    rc.checkpoint.seq = out.len();
                    names.push(params.source.names[k].clone());
                    kept_ok.push(kept[k]);
                    out.push(rc);
                }
                Err(s) => skipped.push(s),
            }
        }
        skipped.sort_by_key(|s| s.index);
        if out.is_empty() {
            let why = skipped
                .first()
                .map_or("the flight has no frames".to_string(), |s| {
                    format!(
                        "frame {} (line {}): {}",
                        frames[s.index].image.display(),
                        frames[s.index].line,
                        s.reason
                    )
                });
            return Err(Error::invalid(
                "flight",
                format!("{} frames", frames.len()),
                format!("no frame can be a reference; the first skipped: {why}"),
            ));
        }
        params.source.names = names;
        let base = Self::from_checkpoints(params, out, &methods)?;
        Ok(FlightBase {
            base,
            kept: kept_ok,
            skipped,
        })
    }
}

/// A flight frame's view: its heading, roll and pitch, its height above
/// the flat ground (z = 0) and the base's field of view.
fn flight_view(f: &FlightFrame, params: &BaseParams) -> Result<ViewGeometry> {
    let view = ViewGeometry {
        heading_deg: f.heading_deg,
        altitude_m: f.z_m,
        hfov_deg: params.hfov_deg,
        roll_deg: f.roll_deg,
        pitch_deg: f.pitch_deg,
    };
    view.validate().map_err(|e| {
        Error::invalid(
            format!("frame {} (line {})", f.image.display(), f.line),
            format!("z_m {} roll {} pitch {}", f.z_m, f.roll_deg, f.pitch_deg),
            e.to_string(),
        )
    })?;
    Ok(view)
}

/// The frame pixels' bounding box (x0, y0, x1, y1, inclusive) of the
/// north-up square of side `extent_m` centred on the nadir point, or
/// `None` when a corner of the square is outside the frame (or behind the
/// camera).
fn covered_box(view: &ViewGeometry, size: (usize, usize), extent_m: f64) -> Option<[usize; 4]> {
    let h = extent_m / 2.0;
    let (w, ht) = (size.0 as f64, size.1 as f64);
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for (e, n) in [(-h, -h), (h, -h), (-h, h), (h, h)] {
        let (x, y) = frame_pixel_of_ground(view, size, (e, n))?;
        if !(x >= -0.5 && y >= -0.5 && x <= w - 0.5 && y <= ht - 0.5) {
            return None;
        }
        b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
    }
    let clamp = |v: f64, n: usize| v.round().clamp(0.0, (n - 1) as f64) as usize;
    Some([
        clamp(b[0], size.0),
        clamp(b[1], size.1),
        clamp(b[2], size.0),
        clamp(b[3], size.1),
    ])
}

/// Sharpness of a frame over a box: the mean squared discrete Laplacian
/// (4 f − the four neighbours) over the variance of the pixels. Blur
/// lowers it quickly (by about σ⁴ for a Gaussian of σ px on fine detail);
/// it depends on the terrain too, hence the rule relative to the flight's
/// median. `None` for a flat box (or one under 3×3 px).
fn sharpness(frame: &GrayImage, [x0, y0, x1, y1]: [usize; 4]) -> Option<f64> {
    if x1 < x0 + 2 || y1 < y0 + 2 {
        return None;
    }
    let at = |x: usize, y: usize| f64::from(frame.get(x, y));
    let (mut sum, mut sq, mut n) = (0.0, 0.0, 0usize);
    let mut lap = 0.0;
    for y in y0 + 1..y1 {
        for x in x0 + 1..x1 {
            let v = at(x, y);
            sum += v;
            sq += v * v;
            n += 1;
            let l = 4.0 * v - at(x - 1, y) - at(x + 1, y) - at(x, y - 1) - at(x, y + 1);
            lap += l * l;
        }
    }
    let n = n as f64;
    let var = sq / n - (sum / n).powi(2);
    let flat = var <= crate::imagery::FLAT_RELATIVE_STD.powi(2) * (sq / n).max(1e-30);
    (!flat && var > 0.0).then(|| lap / n / var)
}

/// A checkpoint from a flight frame: the corrected view over the reference
/// square at three sizes (M×M structural, the fine image, the reference at
/// the base GSD for the adequacy profile), as a live frame is corrected.
fn flight_checkpoint(
    cp: Checkpoint,
    frame: &GrayImage,
    view: &ViewGeometry,
    params: &BaseParams,
    methods: &Methods,
) -> Result<ReferenceCheckpoint> {
    let extent_m = params.reference_px() as f64 * params.gsd_m();
    let side = frame.width().min(frame.height()) as f64;
    let over = |size: usize| SignalConfig {
        gsd_m: Some(extent_m / side),
        size,
        working_area: WorkingArea {
            shape: AreaShape::Square,
            fraction: 1.0,
        },
        ..params.signal.clone()
    };
    let structural = structural_image(frame, &over(params.structural_px()), Some(view))?;
    let r = params.search_radius_px();
    if window(&structural, r, r, params.window_px()).is_none() {
        return Err(Error::FlatTerrain { std_dev: 0.0 });
    }
    let fine = structural_image(frame, &over(params.fine_px()), Some(view))?;
    let orientation = if params.uses_orientation() {
        let twice = structural_image(frame, &over(2 * params.structural_px()), Some(view))?;
        Some(orientation_image(&twice)?)
    } else {
        None
    };
    let reference = structural_image(frame, &over(params.reference_px()), Some(view))?;
    let profile = assess_checkpoint(&reference, params, methods).to_json();
    Ok(ReferenceCheckpoint::new(
        cp,
        structural,
        orientation,
        FineImage::quantize(&fine)?,
        profile,
    ))
}
