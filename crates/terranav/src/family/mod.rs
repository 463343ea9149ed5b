//! Artificial families Ω_h of a base image (paper §3.3, eq. 2).
//!
//! Ω_h = {S_j}, S_j = 𝔍{T_{j·h} C_s}, j = −n..n: the base image is
//! transformed by a controlled transformation T of strength j·h, and every
//! member goes through the same pipeline as any frame
//! ([`crate::imagery::structural_image`], then the linearisation of each
//! method). The transformations are those the paper lists: spatial shift,
//! rotation, scale, brightness/contrast, noise, blur and local elastic
//! distortion. Everything random is seeded: the same call gives the same
//! family.
//!
//! # Shifts are not circular
//!
//! Every member is an equal-size **window** cut from the base image, with a
//! margin of `m = n·h_max` pixels on each side: member j of a shift family
//! with step h is the window at offset `m + j·h` along the axis (the
//! "common-overlap crop"). Real motion of the camera brings new terrain into
//! the frame at one edge and loses it at the other; a *circular* shift
//! would instead wrap the lost edge round, which leaves the Fourier magnitude
//! spectrum of a raster signal exactly unchanged, so FT would look perfectly
//! stable. [`ShiftMode::Circular`] exists only to be refused with that
//! explanation.
//!
//! The other transformations are applied to the whole base image (rotation
//! and scale about its centre, bilinear sampling, border replicated) and the
//! centre window is then cut, so no invented border enters the window.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::imagery::GrayImage;

/// Direction of a shift family.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShiftAxis {
    /// Along x (east): member j is moved by (j·h, 0).
    #[default]
    X,
    /// Along y (south): member j is moved by (0, j·h).
    Y,
    /// Diagonal: member j is moved by (j·h, j·h).
    Xy,
}

impl std::str::FromStr for ShiftAxis {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "x" => Ok(ShiftAxis::X),
            "y" => Ok(ShiftAxis::Y),
            "xy" | "diagonal" => Ok(ShiftAxis::Xy),
            _ => Err(Error::invalid("axis", s, "expected x, y or xy")),
        }
    }
}

impl std::fmt::Display for ShiftAxis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ShiftAxis::X => "x",
            ShiftAxis::Y => "y",
            ShiftAxis::Xy => "xy",
        })
    }
}

impl ShiftAxis {
    /// Unit displacement (dx, dy) of one step.
    fn unit(self) -> (i64, i64) {
        match self {
            ShiftAxis::X => (1, 0),
            ShiftAxis::Y => (0, 1),
            ShiftAxis::Xy => (1, 1),
        }
    }
}

/// How a shifted member is made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShiftMode {
    /// Equal-size windows of the base at offsets margin + j·h (see the
    /// module docs). The only accepted mode.
    #[default]
    Crop,
    /// A circular (wrap-around) shift: always refused with
    /// [`Error::CircularShiftFamily`], since it leaves the Fourier magnitude
    /// unchanged and so would make FT look perfectly stable.
    Circular,
}

/// One transformation T of a base image with its strength: what turns the
/// base into a perturbed member.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Perturbation {
    /// Rotation about the image centre by `angle_deg` (counter-clockwise in
    /// the image as displayed), bilinear, border replicated.
    Rotation {
        /// Angle, degrees.
        angle_deg: f64,
    },
    /// Scaling about the image centre by `factor` (> 1 zooms in).
    Scale {
        /// Scale factor (> 0).
        factor: f64,
    },
    /// Brightness and contrast: v' = gain · v^gamma + bias on values clipped
    /// to [0, 1]. A pure gain and bias is undone by the z-score of the
    /// pipeline; gamma is the part that survives it.
    Brightness {
        /// Contrast gain (> 0).
        gain: f64,
        /// Brightness offset.
        bias: f64,
        /// Gamma (> 0), 1 for none.
        gamma: f64,
    },
    /// Additive Gaussian noise of standard deviation `sigma` (in the image's
    /// value units, [0, 1] for grayscale), seeded.
    Noise {
        /// Standard deviation (≥ 0).
        sigma: f64,
        /// Seed of the noise generator.
        seed: u64,
    },
    /// Gaussian blur of standard deviation `sigma_px` pixels, border
    /// replicated.
    Blur {
        /// Standard deviation, pixels (≥ 0).
        sigma_px: f64,
    },
    /// Local elastic distortion: every pixel is displaced by a smooth random
    /// field (white noise blurred by a Gaussian of `smoothness_px`, scaled so
    /// its largest displacement is `amplitude_px`), seeded.
    Elastic {
        /// Largest displacement, pixels (≥ 0).
        amplitude_px: f64,
        /// Correlation length of the field, pixels (> 0).
        smoothness_px: f64,
        /// Seed of the field.
        seed: u64,
    },
    /// Inversion of a texture class (a change of band or season:
    /// vegetation dark in the visible is bright in near-infrared): values
    /// below the image's `quantile` q are folded about it, v' = 2q − v. The
    /// edges stay where they were (|∇v| is kept, its sign flips in the
    /// folded class), the grey levels do not — no gain, offset or gamma
    /// undoes it.
    Fold {
        /// The quantile of the image's values folded about, in (0, 1).
        quantile: f64,
    },
    /// Haze thickening across the scene: the atmospheric scattering model
    /// I = t·J + (1 − t)·A (Koschmieder; He et al., IEEE TPAMI 2011,
    /// doi:10.1109/TPAMI.2010.168) with the airlight A the image's
    /// brightest value and the transmission t falling linearly from 1 at
    /// one edge to `transmission` at the opposite one, towards
    /// `azimuth_deg` (clockwise from up). A uniform t would be a gain and
    /// an offset, which the z-score undoes; the gradient of t is what
    /// survives it: contrast fades across the frame.
    Haze {
        /// Transmission at the hazy edge, in (0, 1] (1: none).
        transmission: f64,
        /// Direction the haze thickens towards, degrees clockwise from up.
        azimuth_deg: f64,
    },
    /// A low sun: long shadows cast away from it. The values are read as
    /// heights (bright is high, the image's range normalised to 0..1); a
    /// pixel is in shadow when some point towards the sun, t pixels away
    /// (t = 1, 2, … ≤ `shadow_px`), stands higher than it by more than
    /// t / `shadow_px`, so the highest point casts a shadow `shadow_px`
    /// long onto the lowest ground. A shadowed value keeps only the diffuse
    /// light: v' = (1 − `darkening`)·v. Edges facing away from the sun
    /// darken, those facing it do not: what the sun's direction does to
    /// the gradients, which no curve of grey levels undoes.
    LowSun {
        /// Direction of the sun, degrees clockwise from up.
        azimuth_deg: f64,
        /// Length of the highest point's shadow, pixels (> 0).
        shadow_px: f64,
        /// Share of the light lost in shadow, in [0, 1].
        darkening: f64,
    },
}

impl Perturbation {
    /// Applies the transformation to `image` (same size out).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field for an out-of-range
    /// strength (a scale factor ≤ 0, a negative σ, a non-finite value).
    pub fn apply(&self, image: &GrayImage) -> Result<GrayImage> {
        self.validate()?;
        let (w, h) = (image.width(), image.height());
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        match *self {
            Perturbation::Rotation { angle_deg } => {
                let (s, c) = angle_deg.to_radians().sin_cos();
                Ok(warp(image, |x, y| {
                    let (dx, dy) = (x - cx, y - cy);
                    (cx + c * dx - s * dy, cy + s * dx + c * dy)
                }))
            }
            Perturbation::Scale { factor } => Ok(warp(image, |x, y| {
                (cx + (x - cx) / factor, cy + (y - cy) / factor)
            })),
            Perturbation::Brightness { gain, bias, gamma } => {
                let data = image
                    .pixels()
                    .iter()
                    .map(|&v| {
                        let v = f64::from(v).clamp(0.0, 1.0);
                        (gain * v.powf(gamma) + bias) as f32
                    })
                    .collect();
                GrayImage::new(w, h, data)
            }
            Perturbation::Noise { sigma, seed } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let data = image
                    .pixels()
                    .iter()
                    .map(|&v| (f64::from(v) + sigma * gaussian(&mut rng)) as f32)
                    .collect();
                GrayImage::new(w, h, data)
            }
            Perturbation::Blur { sigma_px } => {
                let blurred = gaussian_blur(
                    &image
                        .pixels()
                        .iter()
                        .map(|&v| f64::from(v))
                        .collect::<Vec<_>>(),
                    w,
                    h,
                    sigma_px,
                );
                GrayImage::new(w, h, blurred.into_iter().map(|v| v as f32).collect())
            }
            Perturbation::Elastic {
                amplitude_px,
                smoothness_px,
                seed,
            } => {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let field = |rng: &mut ChaCha8Rng| {
                    let noise: Vec<f64> = (0..w * h).map(|_| gaussian(rng)).collect();
                    gaussian_blur(&noise, w, h, smoothness_px)
                };
                let fx = field(&mut rng);
                let fy = field(&mut rng);
                let peak = fx
                    .iter()
                    .zip(&fy)
                    .map(|(a, b)| a.hypot(*b))
                    .fold(0.0_f64, f64::max);
                let k = if peak > 0.0 { amplitude_px / peak } else { 0.0 };
                Ok(warp(image, |x, y| {
                    let i = (y as usize) * w + x as usize;
                    (x + k * fx[i], y + k * fy[i])
                }))
            }
            Perturbation::Haze {
                transmission,
                azimuth_deg,
            } => {
                let airlight = image.pixels().iter().copied().fold(f32::MIN, f32::max);
                let (ux, uy) = direction(azimuth_deg);
                // The position along the direction, 0 at the clear edge and
                // 1 at the hazy one (the image's extreme corners).
                let along = |x: f64, y: f64| (x - cx) * ux + (y - cy) * uy;
                let reach = cx * ux.abs() + cy * uy.abs();
                let data = image
                    .pixels()
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        let (x, y) = ((i % w) as f64, (i / w) as f64);
                        let u = if reach > 0.0 {
                            0.5 + 0.5 * along(x, y) / reach
                        } else {
                            0.0
                        };
                        let t = 1.0 - (1.0 - transmission) * u;
                        (t * f64::from(v) + (1.0 - t) * f64::from(airlight)) as f32
                    })
                    .collect();
                GrayImage::new(w, h, data)
            }
            Perturbation::LowSun {
                azimuth_deg,
                shadow_px,
                darkening,
            } => {
                let p = image.pixels();
                let lo = p.iter().copied().fold(f32::MAX, f32::min);
                let hi = p.iter().copied().fold(f32::MIN, f32::max);
                let range = f64::from(hi - lo);
                let (ux, uy) = direction(azimuth_deg);
                let steps = shadow_px.ceil() as usize;
                let height = |v: f32| {
                    if range > 0.0 {
                        f64::from(v - lo) / range
                    } else {
                        0.0
                    }
                };
                let data = p
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        let (x, y) = ((i % w) as f64, (i / w) as f64);
                        let own = height(v);
                        let shadowed = (1..=steps).any(|t| {
                            let t = t as f64;
                            let (sx, sy) = (x + t * ux, y + t * uy);
                            let inside = sx >= 0.0
                                && sy >= 0.0
                                && sx <= (w - 1) as f64
                                && sy <= (h - 1) as f64;
                            inside && height(bilinear(image, sx, sy)) - own > t / shadow_px
                        });
                        if shadowed {
                            ((1.0 - darkening) * f64::from(v)) as f32
                        } else {
                            v
                        }
                    })
                    .collect();
                GrayImage::new(w, h, data)
            }
            Perturbation::Fold { quantile } => {
                let mut sorted: Vec<f32> = image.pixels().to_vec();
                sorted.sort_by(f32::total_cmp);
                let i = ((sorted.len() - 1) as f64 * quantile).round() as usize;
                let q = sorted[i.min(sorted.len() - 1)];
                let data = image
                    .pixels()
                    .iter()
                    .map(|&v| if v < q { 2.0 * q - v } else { v })
                    .collect();
                GrayImage::new(w, h, data)
            }
        }
    }

    fn validate(&self) -> Result<()> {
        let check = |field: &str, v: f64, ok: bool, why: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::invalid(field, v, why))
            }
        };
        match *self {
            Perturbation::Rotation { angle_deg } => {
                check("angle_deg", angle_deg, true, "must be finite")
            }
            Perturbation::Scale { factor } => check("factor", factor, factor > 0.0, "must be > 0"),
            Perturbation::Brightness { gain, bias, gamma } => {
                check("gain", gain, gain > 0.0, "must be > 0")?;
                check("bias", bias, true, "must be finite")?;
                check("gamma", gamma, gamma > 0.0, "must be > 0")
            }
            Perturbation::Noise { sigma, .. } => check("sigma", sigma, sigma >= 0.0, "must be ≥ 0"),
            Perturbation::Blur { sigma_px } => {
                check("sigma_px", sigma_px, sigma_px >= 0.0, "must be ≥ 0")
            }
            Perturbation::Elastic {
                amplitude_px,
                smoothness_px,
                ..
            } => {
                check(
                    "amplitude_px",
                    amplitude_px,
                    amplitude_px >= 0.0,
                    "must be ≥ 0",
                )?;
                check(
                    "smoothness_px",
                    smoothness_px,
                    smoothness_px > 0.0,
                    "must be > 0",
                )
            }
            Perturbation::Fold { quantile } => check(
                "quantile",
                quantile,
                quantile > 0.0 && quantile < 1.0,
                "must be in (0, 1)",
            ),
            Perturbation::Haze {
                transmission,
                azimuth_deg,
            } => {
                check(
                    "transmission",
                    transmission,
                    transmission > 0.0 && transmission <= 1.0,
                    "must be in (0, 1]",
                )?;
                check("azimuth_deg", azimuth_deg, true, "must be finite")
            }
            Perturbation::LowSun {
                azimuth_deg,
                shadow_px,
                darkening,
            } => {
                check("azimuth_deg", azimuth_deg, true, "must be finite")?;
                check(
                    "shadow_px",
                    shadow_px,
                    shadow_px > 0.0 && shadow_px <= 1e4,
                    "must be in (0, 10000] pixels",
                )?;
                check(
                    "darkening",
                    darkening,
                    (0.0..=1.0).contains(&darkening),
                    "must be in [0, 1]",
                )
            }
        }
    }

    /// A set of moderate perturbations of every kind the paper lists, for
    /// C5 discrimination and for query sets: rotation ±4°, scale ×0.95 and
    /// ×1.05, gamma 0.8 and 1.25, noise σ = 0.03, blur σ = 1 px, elastic
    /// distortion of 1.5 px, the appearance change of a band or season
    /// (the darkest 30 % and 50 % of the values folded, [`Perturbation::Fold`]),
    /// haze thickening to a transmission of 0.5 across the image
    /// ([`Perturbation::Haze`]) and a low sun from the south-east casting
    /// shadows up to 6 px long that take half the light
    /// ([`Perturbation::LowSun`]); seeds derived from `seed`.
    pub fn standard_set(seed: u64) -> Vec<Perturbation> {
        vec![
            Perturbation::Rotation { angle_deg: 4.0 },
            Perturbation::Rotation { angle_deg: -4.0 },
            Perturbation::Scale { factor: 0.95 },
            Perturbation::Scale { factor: 1.05 },
            Perturbation::Brightness {
                gain: 1.0,
                bias: 0.0,
                gamma: 0.8,
            },
            Perturbation::Brightness {
                gain: 0.9,
                bias: 0.05,
                gamma: 1.25,
            },
            Perturbation::Noise {
                sigma: 0.03,
                seed: seed.wrapping_mul(2).wrapping_add(1),
            },
            Perturbation::Blur { sigma_px: 1.0 },
            Perturbation::Elastic {
                amplitude_px: 1.5,
                smoothness_px: 4.0,
                seed: seed.wrapping_mul(2).wrapping_add(2),
            },
            Perturbation::Fold { quantile: 0.3 },
            Perturbation::Fold { quantile: 0.5 },
            Perturbation::Haze {
                transmission: 0.5,
                azimuth_deg: 45.0,
            },
            Perturbation::LowSun {
                azimuth_deg: 135.0,
                shadow_px: 6.0,
                darkening: 0.5,
            },
        ]
    }
}

/// How the members of a family differ from the base: a shift (the paper's
/// experiments) or one of the other transformations, with strength j·h.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum FamilyKind {
    /// Spatial shift by j·h pixels along `axis` (h whole pixels).
    Shift {
        /// Direction.
        axis: ShiftAxis,
        /// Crop (accepted) or circular (refused).
        mode: ShiftMode,
    },
    /// Rotation by j·h degrees.
    Rotation,
    /// Scale by a factor 1 + j·h.
    Scale,
    /// Gamma 1 + j·h (brightness/contrast that survives the z-score).
    Brightness,
    /// Noise of σ = |j|·h; the two sides use different seeds.
    Noise {
        /// Seed of the noise.
        seed: u64,
    },
    /// Blur of σ = |j|·h pixels (the two sides are equal: C2 = 0).
    Blur,
    /// Elastic distortion of amplitude |j|·h pixels (smoothness 4 px); the
    /// two sides use different seeds.
    Elastic {
        /// Seed of the field.
        seed: u64,
    },
}

impl Default for FamilyKind {
    fn default() -> Self {
        FamilyKind::Shift {
            axis: ShiftAxis::X,
            mode: ShiftMode::Crop,
        }
    }
}

/// The window geometry shared by all families of one assessment.
///
/// Every member, of every step, is a `size.0 × size.1` window of the base:
/// the base minus `margin_px` on each side, so members of families with
/// different steps are equal-size and share S_0 (the centre window).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Windows {
    /// Margin m = n·h_max on each side, pixels.
    pub margin_px: usize,
    /// Window width, pixels.
    pub width: usize,
    /// Window height, pixels.
    pub height: usize,
}

impl Windows {
    /// Windows for families of `n` members each side with steps up to
    /// `max_step_px` along `axis` (margins only where the shift goes, but
    /// square windows keep the structural image undistorted: the margin is
    /// applied on both axes).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `n`) for n = 0, (field `steps`) when
    /// the base is too small for the margin (the window would be under 8
    /// pixels).
    pub fn for_base(base: &GrayImage, n: usize, max_step_px: usize) -> Result<Self> {
        if n == 0 {
            return Err(Error::invalid(
                "n",
                0,
                "a family needs at least one member on each side (n ≥ 1)",
            ));
        }
        let margin = n.saturating_mul(max_step_px);
        let (w, h) = (base.width(), base.height());
        let min_side = w.min(h);
        if margin.saturating_mul(2).saturating_add(8) > min_side {
            return Err(Error::invalid(
                "steps",
                max_step_px,
                format!(
                    "n·h = {margin} px of margin on each side leaves less than 8 px of a {w}×{h} base; use a smaller n or step, or a larger base"
                ),
            ));
        }
        Ok(Windows {
            margin_px: margin,
            width: w - 2 * margin,
            height: h - 2 * margin,
        })
    }

    /// The window of `image` whose top-left corner is (margin + dx, margin + dy).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] (field `offset`) if it leaves the image.
    pub fn cut(&self, image: &GrayImage, dx: i64, dy: i64) -> Result<GrayImage> {
        let x0 = self.margin_px as i64 + dx;
        let y0 = self.margin_px as i64 + dy;
        if x0 < 0
            || y0 < 0
            || x0 as usize + self.width > image.width()
            || y0 as usize + self.height > image.height()
        {
            return Err(Error::invalid(
                "offset",
                format!("({dx}, {dy})"),
                format!(
                    "the {}×{} window leaves the {}×{} base",
                    self.width,
                    self.height,
                    image.width(),
                    image.height()
                ),
            ));
        }
        crop(image, x0 as usize, y0 as usize, self.width, self.height)
    }

    /// The centre window, S_0's image.
    ///
    /// # Errors
    /// As [`Windows::cut`] (never, for the base these windows were made for).
    pub fn centre(&self, image: &GrayImage) -> Result<GrayImage> {
        self.cut(image, 0, 0)
    }
}

/// The images of one family: the base window and its members j = 1..n on
/// each side.
#[derive(Clone, Debug, PartialEq)]
pub struct FamilyImages {
    /// Step h (pixels for shifts and blur, degrees for rotation, …).
    pub step: f64,
    /// Member j = 0: the centre window of the untransformed base.
    pub base: GrayImage,
    /// Members j = +1..+n.
    pub right: Vec<GrayImage>,
    /// Members j = −1..−n.
    pub left: Vec<GrayImage>,
}

/// Builds the images of family Ω_h of `kind` with step `step` and `n`
/// members on each side, every member a window of `base` with the geometry
/// `windows` (eq. 2).
///
/// # Errors
/// [`Error::CircularShiftFamily`] for a circular shift,
/// [`Error::InvalidParameter`] for n = 0 (field `n`), a step that is not
/// positive and finite (field `step`), a shift step that is not a whole
/// number of pixels or exceeds the margin, and the errors of
/// [`Perturbation::apply`].
pub fn build(
    base: &GrayImage,
    windows: &Windows,
    kind: FamilyKind,
    step: f64,
    n: usize,
) -> Result<FamilyImages> {
    if n == 0 {
        return Err(Error::invalid(
            "n",
            0,
            "a family needs at least one member on each side (n ≥ 1)",
        ));
    }
    if !(step.is_finite() && step > 0.0) {
        return Err(Error::invalid("step", step, "must be finite and > 0"));
    }
    let centre = windows.centre(base)?;
    let member = |j: i64| -> Result<GrayImage> {
        let t = j as f64 * step;
        let a = t.abs();
        let side_seed = |seed: u64| seed.wrapping_mul(1000).wrapping_add((j + 500) as u64);
        let p = match kind {
            FamilyKind::Shift { axis, mode } => {
                if mode == ShiftMode::Circular {
                    return Err(Error::CircularShiftFamily);
                }
                if step.fract() != 0.0 {
                    return Err(Error::invalid(
                        "step",
                        step,
                        "a shift step must be a whole number of pixels",
                    ));
                }
                let (ux, uy) = axis.unit();
                let s = t as i64;
                return windows.cut(base, ux * s, uy * s);
            }
            FamilyKind::Rotation => Perturbation::Rotation { angle_deg: t },
            FamilyKind::Scale => Perturbation::Scale { factor: 1.0 + t },
            FamilyKind::Brightness => Perturbation::Brightness {
                gain: 1.0,
                bias: 0.0,
                gamma: 1.0 + t,
            },
            FamilyKind::Noise { seed } => Perturbation::Noise {
                sigma: a,
                seed: side_seed(seed),
            },
            FamilyKind::Blur => Perturbation::Blur { sigma_px: a },
            FamilyKind::Elastic { seed } => Perturbation::Elastic {
                amplitude_px: a,
                smoothness_px: 4.0,
                seed: side_seed(seed),
            },
        };
        windows.centre(&p.apply(base)?)
    };
    let n_i = n as i64;
    let right = (1..=n_i).map(member).collect::<Result<Vec<_>>>()?;
    let left = (1..=n_i).map(|j| member(-j)).collect::<Result<Vec<_>>>()?;
    Ok(FamilyImages {
        step,
        base: centre,
        right,
        left,
    })
}

/// The sub-image `w`×`h` at (x0, y0).
///
/// # Errors
/// [`Error::InvalidParameter`] (field `crop`) if it leaves the image or is
/// empty.
pub fn crop(image: &GrayImage, x0: usize, y0: usize, w: usize, h: usize) -> Result<GrayImage> {
    if w == 0 || h == 0 || x0 + w > image.width() || y0 + h > image.height() {
        return Err(Error::invalid(
            "crop",
            format!("{w}×{h} at ({x0}, {y0})"),
            format!(
                "must lie inside the {}×{} image",
                image.width(),
                image.height()
            ),
        ));
    }
    let src = image.pixels();
    let iw = image.width();
    let mut data = Vec::with_capacity(w * h);
    for y in y0..y0 + h {
        data.extend_from_slice(&src[y * iw + x0..y * iw + x0 + w]);
    }
    GrayImage::new(w, h, data)
}

/// The square base of an assessment: the centre square of `image`,
/// area-resampled to `side`×`side` ([`resize_area`]); `side = 0` returns the
/// image unchanged. Shift steps are then in pixels of this base (at the
/// default 96, a step of 4 is about 4 % of a 56-px member window).
///
/// # Errors
/// Those of [`crop`] and [`resize_area`] (never, for a valid image).
pub fn square_base(image: &GrayImage, side: usize) -> Result<GrayImage> {
    if side == 0 {
        return Ok(image.clone());
    }
    let s = image.width().min(image.height());
    let sq = crop(
        image,
        (image.width() - s) / 2,
        (image.height() - s) / 2,
        s,
        s,
    )?;
    resize_area(&sq, side, side)
}

/// Area-averaging resize of `image` to `w`×`h` (box filter over the source
/// pixels each target pixel covers, fractional edges weighted). Used to bring
/// a large aerial image to the base size of an assessment.
///
/// # Errors
/// [`Error::EmptyImage`] for a zero target size.
pub fn resize_area(image: &GrayImage, w: usize, h: usize) -> Result<GrayImage> {
    if w == 0 || h == 0 {
        return Err(Error::EmptyImage {
            width: w,
            height: h,
        });
    }
    let (sw, sh) = (image.width(), image.height());
    let weights = |src: usize, dst: usize| -> Vec<Vec<(usize, f64)>> {
        let scale = src as f64 / dst as f64;
        (0..dst)
            .map(|i| {
                let (a, b) = (i as f64 * scale, (i + 1) as f64 * scale);
                let mut taps = Vec::new();
                let mut k = a.floor() as usize;
                while (k as f64) < b && k < src {
                    let lo = a.max(k as f64);
                    let hi = b.min(k as f64 + 1.0);
                    if hi > lo {
                        taps.push((k, hi - lo));
                    }
                    k += 1;
                }
                if taps.is_empty() {
                    // Upsampling: nearest source pixel.
                    taps.push((((a + b) / 2.0).floor().min((src - 1) as f64) as usize, 1.0));
                }
                let total: f64 = taps.iter().map(|t| t.1).sum();
                taps.into_iter().map(|(k, v)| (k, v / total)).collect()
            })
            .collect()
    };
    let wx = weights(sw, w);
    let wy = weights(sh, h);
    let src = image.pixels();
    // Rows first: sh × w.
    let mut tmp = vec![0.0_f64; sh * w];
    for y in 0..sh {
        for (x, taps) in wx.iter().enumerate() {
            tmp[y * w + x] = taps
                .iter()
                .map(|&(k, v)| f64::from(src[y * sw + k]) * v)
                .sum();
        }
    }
    let mut data = Vec::with_capacity(w * h);
    for taps in &wy {
        for x in 0..w {
            data.push(taps.iter().map(|&(k, v)| tmp[k * w + x] * v).sum::<f64>() as f32);
        }
    }
    GrayImage::new(w, h, data)
}

/// The unit vector (x right, y down) of a direction `azimuth_deg`
/// clockwise from up.
fn direction(azimuth_deg: f64) -> (f64, f64) {
    let (s, c) = azimuth_deg.to_radians().sin_cos();
    (s, -c)
}

/// A standard normal sample (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Output pixel (x, y) takes the input at `source(x, y)`, bilinear, border
/// replicated.
fn warp(image: &GrayImage, source: impl Fn(f64, f64) -> (f64, f64)) -> GrayImage {
    let (w, h) = (image.width(), image.height());
    let mut data = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = source(x as f64, y as f64);
            data.push(bilinear(image, sx, sy));
        }
    }
    // Bilinear interpolation of finite values is finite; the size is unchanged.
    GrayImage::new(w, h, data).unwrap_or_else(|_| image.clone())
}

fn bilinear(image: &GrayImage, x: f64, y: f64) -> f32 {
    let (w, h) = (image.width(), image.height());
    let x = if x.is_finite() {
        x.clamp(0.0, (w - 1) as f64)
    } else {
        0.0
    };
    let y = if y.is_finite() {
        y.clamp(0.0, (h - 1) as f64)
    } else {
        0.0
    };
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let p = image.pixels();
    let v = |xx: usize, yy: usize| f64::from(p[yy * w + xx]);
    let top = v(x0, y0) * (1.0 - fx) + v(x1, y0) * fx;
    let bottom = v(x0, y1) * (1.0 - fx) + v(x1, y1) * fx;
    (top * (1.0 - fy) + bottom * fy) as f32
}

/// Separable Gaussian blur, kernel radius ⌈3σ⌉, border replicated; σ = 0
/// returns the input.
fn gaussian_blur(data: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 {
        return data.to_vec();
    }
    let r = (3.0 * sigma).ceil() as i64;
    let kernel: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let kernel: Vec<f64> = kernel.iter().map(|k| k / total).collect();
    let clamp = |v: i64, n: usize| v.clamp(0, n as i64 - 1) as usize;
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = kernel
                .iter()
                .enumerate()
                .map(|(k, c)| c * data[y * w + clamp(x as i64 + k as i64 - r, w)])
                .sum();
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = kernel
                .iter()
                .enumerate()
                .map(|(k, c)| c * tmp[clamp(y as i64 + k as i64 - r, h) * w + x])
                .sum();
        }
    }
    out
}

#[cfg(test)]
mod tests;
