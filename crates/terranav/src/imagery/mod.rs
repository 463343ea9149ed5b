//! Frame → corrected, normalised, scaled working area C_s(x, y) (paper §3.2).
//!
//! The pipeline, in order: BT.601 grayscale `I(x, y) → C(x, y)`, noise
//! suppression, geometric correction (north-up by heading, a fixed ground
//! sampling distance from altitude and field of view, roll/pitch by a
//! homography), the informative region ("working area"), scaling to N×N,
//! brightness normalisation and optional quantisation. The result is the
//! input of the linearisation operator 𝔍 (eq. 1, module `signal`, the next
//! level of the data flow; this module imports nothing from it).
//!
//! Grayscale comes first: luma is a linear function of the sRGB values, so the
//! linear steps (Gaussian blur, resampling) give the same result before or
//! after it, at a third of the cost.
//!
//! # Data flow, one file per step
//!
//! ```text
//! image::DynamicImage
//!   │ grayscale.rs   grayscale(): BT.601 luma
//!   ▼
//! GrayImage C(x, y)                          raster.rs: GrayImage, crops
//!   │ denoise.rs     Denoise: Gaussian / median, only where read
//!   │ view.rs        ViewGeometry: heading, GSD, tilt homography K·R·K⁻¹
//!   │ source.rs      SourceMap: C_s → frame in one projective map
//!   │ area.rs        WorkingArea: centred square or disc, its mask
//!   │ scale.rs       area averaging to N×N (exact box weights), or
//!   │ source.rs      bilinear supersampling when rotated or tilted
//!   │ normalize.rs   Normalization: z-score / histogram equalisation,
//!   │                quantisation to K levels
//!   ▼
//! C_s, N×N GrayImage ── window.rs: window(), z-scored N×N crops of it
//!   │
//!   ▼ (module signal: S(t) = 𝔍{C_s}, eq. 1)
//! ```
//!
//! [`structural_image`] (this file) runs the steps in that order, configured
//! by [`ImageryConfig`] (config.rs), the settings of every step.
//!
//! # How each step is done
//!
//! - Grayscale ([`grayscale()`]): `Y = 0.299 R + 0.587 G + 0.114 B` on sRGB
//!   values in [0, 1].
//! - Noise suppression ([`Denoise`]): Gaussian (default σ = 1 source pixel,
//!   kernel radius ⌈3σ⌉) or median, border replicated, on the source frame
//!   before any resampling, and only on the part of the frame the working
//!   area needs.
//! - Geometric correction and scaling ([`structural_image`], [`ViewGeometry`]):
//!   one inverse map from C_s to the source frame (rotation by −heading,
//!   resampling to `gsd_m`, tilt homography), so the corrected frame is never
//!   built. Each C_s pixel is the average of the (denoised) frame over its
//!   footprint: exact box weights when the map is axis-aligned (the Gaussian
//!   folded into them), otherwise bilinear samples at most one source pixel
//!   apart, taken on q×q block averages when the footprint is large (see
//!   [`structural_image`]). Outside the frame, the border is replicated.
//! - Working area ([`WorkingArea`]): a centred square or disc, `fraction` of
//!   the corrected frame's shorter side.
//! - Brightness normalisation ([`Normalization`]): z-score over the working
//!   area (population σ); histogram equalisation is by rank (the empirical
//!   CDF) on the N×N values, then z-score. A working area with σ ≤
//!   [`FLAT_RELATIVE_STD`] × its largest absolute value is
//!   [`Error::FlatTerrain`], never a NaN.
//! - Quantisation: K equal-width levels between the working area's minimum
//!   and maximum, z-scored again.
//!
//! Defaults ([`ImageryConfig::default`]): Gaussian σ = 1 px, z-score, no
//! resampling (`gsd_m = None`), the whole square (fraction 1), N = 32, no
//! quantisation.

mod area;
mod config;
mod denoise;
mod grayscale;
mod normalize;
mod patch;
mod raster;
mod represent;
mod scale;
mod source;
#[cfg(test)]
mod testing;
mod view;
mod window;

pub use area::{AreaShape, WorkingArea};
pub use config::{ImageryConfig, MAX_SIZE, MIN_SIZE};
pub use denoise::{Denoise, MAX_MEDIAN_RADIUS_PX, MAX_SIGMA_PX, denoise};
pub use grayscale::{grayscale, luma_bt601};
pub use normalize::{FLAT_RELATIVE_STD, Normalization};
pub use patch::{PATCH_FACTOR, PoseHypothesis, QueryPatch, orientation_channels};
pub use raster::GrayImage;
pub use represent::{PAIR_DELTA, Representation, normalize_pair, orientation_image};
pub use scale::halve;
pub use view::{MAX_TILT_DEG, ViewGeometry};
pub(crate) use window::{SummedArea, lane_sum, max_abs_f32, mean_and_variance};
pub use window::{Windows, window, window_channels, window_is_flat};

use crate::error::{Error, Result};
use area::area_mask;
use denoise::{denoise_raw, gaussian_radius};
use normalize::{normalize, quantize};
use raster::{PixelBox, Raster};
use scale::{Axis, area_average_denoised};
use source::SourceMap;

/// Largest share of the working area that may fall outside the frame (and
/// be filled by border replication) before [`structural_image`] refuses the
/// frame with [`Error::WorkingAreaOutsideFrame`].
pub const MAX_OUTSIDE_FRACTION: f64 = 0.25;

/// The whole of §3.2 for one frame: grayscale frame → C_s (N×N, normalised).
///
/// `config` is an [`ImageryConfig`], or a `&SignalConfig` (module
/// `pipeline`), whose §3.2 steps are taken. `view` enables geometric
/// correction; without it the frame is taken as
/// north-up at its own resolution (and `config.gsd_m` is not used).
///
/// # Geometry
/// The corrected frame is a north-up raster of the source frame's pixel size
/// (W×H) centred on the nadir point, at `config.gsd_m` metres per pixel (or
/// the frame's own GSD when `gsd_m` is `None`): the frame a level camera
/// heading north would take at the altitude where its GSD is `gsd_m`. The
/// working area is a centred square (or disc) of side `fraction·min(W, H)`
/// corrected pixels, so with a fixed `gsd_m` it covers the same ground
/// whatever the altitude of the frame. Each pixel of C_s is the average over
/// its footprint (area averaging, anti-aliased): exact box weights when the
/// correction is axis-aligned (no view, or heading ≡ 0 with no tilt),
/// otherwise a grid of bilinear samples in a single inverse-mapped pass over
/// the working area only: one per source pixel or closer for a footprint of
/// k < 6 source pixels; for a larger one, 3 to 6 per side on the frame
/// box-averaged over q×q blocks, q = ⌊k/3⌋ (exact and separable, the
/// Gaussian folded in), which adds a blur of about q/2 source pixels (a
/// sixth of a C_s pixel). The frame is denoised only where it is read.
///
/// # Borders
/// Points of the working area outside the frame take the value of the
/// nearest border pixel (clamp / replicate), as the blur does at the frame
/// edge. This happens at the corners of a square working area that is
/// rotated (heading not a multiple of 90°) with `fraction` > 1/√2, and when
/// the frame was taken lower than the altitude `gsd_m` needs. When more than
/// [`MAX_OUTSIDE_FRACTION`] of the working area (counted at the centres of
/// the C_s pixels inside it) lies outside, the frame is refused.
///
/// # Errors
/// [`Error::InvalidParameter`] from [`ImageryConfig::validate`] and
/// [`ViewGeometry::validate`]; [`Error::WorkingAreaOutsideFrame`] (see
/// Borders); [`Error::FlatTerrain`] when the working area has no contrast.
pub fn structural_image(
    frame: &GrayImage,
    config: impl Into<ImageryConfig>,
    view: Option<&ViewGeometry>,
) -> Result<GrayImage> {
    let config: &ImageryConfig = &config.into();
    config.validate()?;
    if let Some(view) = view {
        view.validate()?;
    }
    let n = config.size;
    let map = SourceMap::new(frame.width, frame.height, config, view);
    let mask = area_mask(n, config.working_area.shape);

    let outside = map.outside_fraction(frame.width, frame.height, n, &mask);
    if outside > MAX_OUTSIDE_FRACTION {
        return Err(Error::WorkingAreaOutsideFrame {
            outside_fraction: outside,
            limit: MAX_OUTSIDE_FRACTION,
        });
    }

    let mut values = match map.axis_aligned() {
        Some((kx, x0, ky, y0)) => {
            let axes = [
                Axis {
                    scale: kx,
                    offset: x0,
                    len: frame.width,
                    samples: n,
                },
                Axis {
                    scale: ky,
                    offset: y0,
                    len: frame.height,
                    samples: n,
                },
            ];
            let bbox = map.source_bbox(frame.width, frame.height, n, 1);
            area_average_denoised(frame, bbox, axes, config.denoise)
        }
        None => {
            let footprint = map.footprint_px(n);
            let decimation = (footprint / DECIMATION_SAMPLES).floor().max(1.0) as usize;
            let sub = ((footprint / decimation as f64).ceil() as usize).clamp(1, 256);
            let bbox = map.source_bbox(frame.width, frame.height, n, sub);
            if decimation == 1 {
                let margin = match config.denoise {
                    Denoise::None => 0,
                    Denoise::Gaussian { sigma_px } => gaussian_radius(sigma_px),
                    Denoise::Median { radius_px } => radius_px,
                };
                let crop = frame.crop_with_margin(bbox, margin);
                let filtered = denoise_raw(&crop.view(), config.denoise);
                let raster = Raster {
                    data: &filtered,
                    ..crop.view()
                };
                map.supersample(&raster, frame.width, frame.height, n, sub)
            } else {
                // Box-average the denoised frame over q×q blocks first (exact,
                // separable, the Gaussian folded in), then sample that.
                let q = decimation;
                let nx = (bbox.x_max - bbox.x_min) / q + 2;
                let ny = (bbox.y_max - bbox.y_min) / q + 2;
                let axes = [
                    Axis {
                        scale: q as f64,
                        offset: bbox.x_min as f64 - 0.5,
                        len: frame.width,
                        samples: nx,
                    },
                    Axis {
                        scale: q as f64,
                        offset: bbox.y_min as f64 - 0.5,
                        len: frame.height,
                        samples: ny,
                    },
                ];
                let covered = PixelBox {
                    x_min: bbox.x_min,
                    x_max: (bbox.x_min + nx * q - 1).min(frame.width - 1),
                    y_min: bbox.y_min,
                    y_max: (bbox.y_min + ny * q - 1).min(frame.height - 1),
                };
                let blocks = area_average_denoised(frame, covered, axes, config.denoise);
                let raster = Raster {
                    data: &blocks,
                    width: nx,
                    height: ny,
                    x0: 0,
                    y0: 0,
                };
                map.decimated(q, bbox.x_min, bbox.y_min)
                    .supersample(&raster, nx, ny, n, sub)
            }
        }
    };

    normalize(&mut values, &mask, config.normalization)?;
    if let Some(levels) = config.quantization_levels {
        quantize(&mut values, &mask, levels);
    }
    GrayImage::new(n, n, values)
}

/// Target number of samples across a C_s pixel's footprint in the rotated
/// (or tilted) path: a footprint of k source pixels is first box-averaged over
/// q = ⌊k / 3⌋ pixel blocks, then sampled ⌈k/q⌉ (3 to 6) times per side.
/// The blocks and the bilinear sampling add a blur of about q/2 source
/// pixels (a sixth of a C_s pixel) to the exact area average.
const DECIMATION_SAMPLES: f64 = 3.0;

#[cfg(test)]
mod tests {
    use super::testing::{image, pattern};
    use super::*;

    #[test]
    fn denoising_only_the_needed_region_equals_denoising_the_whole_frame() {
        // Every sampling path (exact, bilinear, block-decimated) with every
        // filter must give what filtering the whole frame first gives: the
        // crop margins are right.
        let frame = image(120, 90, pattern);
        let views = [
            None,
            Some(ViewGeometry::level(0.0, 50.0, 60.0)),
            Some(ViewGeometry::level(30.0, 50.0, 60.0)),
            Some(ViewGeometry {
                roll_deg: 4.0,
                pitch_deg: -3.0,
                ..ViewGeometry::level(-70.0, 50.0, 60.0)
            }),
        ];
        let filters = [
            Denoise::Gaussian { sigma_px: 1.3 },
            Denoise::Median { radius_px: 2 },
        ];
        for size in [8, 32] {
            for view in &views {
                for filter in filters {
                    let config = ImageryConfig {
                        denoise: filter,
                        size,
                        working_area: WorkingArea {
                            shape: AreaShape::Square,
                            fraction: 0.6,
                        },
                        ..ImageryConfig::default()
                    };
                    let direct = structural_image(&frame, config, view.as_ref()).unwrap();
                    let filtered = denoise(&frame, filter).unwrap();
                    let plain = ImageryConfig {
                        denoise: Denoise::None,
                        ..config
                    };
                    let two_step = structural_image(&filtered, plain, view.as_ref()).unwrap();
                    for (a, b) in direct.pixels().iter().zip(two_step.pixels()) {
                        assert!(
                            (a - b).abs() < 1e-3,
                            "{size} {view:?} {filter:?}: {a} vs {b}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn random_frames_configs_and_views_never_panic() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..400 {
            let (w, h) = (rng.random_range(1..40), rng.random_range(1..40));
            let frame = image(w, h, |x, y| {
                pattern(x * 3, y * 5) * rng.clone().random::<f32>()
            });
            let config = ImageryConfig {
                denoise: match rng.random_range(0..3) {
                    0 => Denoise::None,
                    1 => Denoise::Gaussian {
                        sigma_px: rng.random_range(0.1..5.0),
                    },
                    _ => Denoise::Median {
                        radius_px: rng.random_range(1..4),
                    },
                },
                normalization: if rng.random() {
                    Normalization::ZScore
                } else {
                    Normalization::HistogramEqualization
                },
                gsd_m: rng.random::<bool>().then(|| rng.random_range(0.01..5.0)),
                working_area: WorkingArea {
                    shape: if rng.random() {
                        AreaShape::Square
                    } else {
                        AreaShape::Disc
                    },
                    fraction: rng.random_range(0.01..=1.0),
                },
                size: rng.random_range(4..48),
                quantization_levels: rng.random::<bool>().then(|| rng.random_range(2..9)),
            };
            let view = rng.random::<bool>().then(|| ViewGeometry {
                heading_deg: rng.random_range(-720.0..720.0),
                altitude_m: rng.random_range(1.0..500.0),
                hfov_deg: rng.random_range(1.0..170.0),
                roll_deg: rng.random_range(-45.0..=45.0),
                pitch_deg: rng.random_range(-45.0..=45.0),
            });
            match structural_image(&frame, config, view.as_ref()) {
                Ok(cs) => {
                    assert_eq!(cs.width(), config.size);
                    assert!(cs.pixels().iter().all(|v| v.is_finite()));
                }
                Err(Error::FlatTerrain { .. } | Error::WorkingAreaOutsideFrame { .. }) => {}
                Err(other) => panic!("unexpected {other} for {config:?} {view:?}"),
            }
        }
    }
}
