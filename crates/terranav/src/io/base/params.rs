//! What a base is built with ([`BaseParams`]), and the sizes derived from
//! it: window N, search radius R, structural side M = N + 2R, the fine
//! image's side and sampling.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::imagery::{AreaShape, Normalization, Representation};
use crate::io::footprint::Camera;
use crate::io::geotiff::Stretch;
use crate::method::{Member, Method, MethodConfig};
use crate::pipeline::SignalConfig;

/// Representations of a new base: brightness and orientation (the
/// adequacy weights decide how much each member counts).
pub const DEFAULT_REPRESENTATIONS: [Representation; 2] = Representation::ALL;

/// Methods run on the orientation representation by default: AM, DM and
/// FT. On Landsat 7 frames in near-infrared against a visible base (DEV,
/// docs/recognition.md) they are the three best orientation members; DTW-O,
/// DDTW-O and WT-O recognise a third as often and cost most of the time
/// (their signals are three channels long).
pub const DEFAULT_ORIENTATION_METHODS: [Method; 3] =
    [Method::Amplitude, Method::Derivative, Method::Fourier];

fn default_orientation_methods() -> Vec<Method> {
    DEFAULT_ORIENTATION_METHODS.to_vec()
}

/// Samples per structural pixel of the fine image by default: 4, i.e.
/// 4N = 128 samples across the query's working area at N = 32.
pub const DEFAULT_FINE_FACTOR: usize = 4;

/// Largest side of a fine image, pixels (a guard on the sizes a damaged
/// or absurd parameter set would give).
const MAX_FINE_PX: usize = 1 << 16;

/// Methods used when none are named: all six.
pub const DEFAULT_METHODS: [Method; 6] = Method::ALL;

/// What a base is built with; stored as JSON in `meta.params` and compared on
/// open.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseParams {
    /// Pipeline of §3.2 (its `gsd_m` is the base GSD, its working area the
    /// query's central working area, its `size` the window side N).
    pub signal: SignalConfig,
    /// Method parameters.
    pub method_config: MethodConfig,
    /// Methods compared (each with its own linearisation from `signal`).
    pub methods: Vec<Method>,
    /// Camera horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Frame width the base expects, pixels.
    pub frame_width_px: usize,
    /// Frame height the base expects, pixels.
    pub frame_height_px: usize,
    /// Nominal altitude above ground of the route, metres.
    pub altitude_m: f64,
    /// Offset search range: ± this fraction of the footprint's shorter side,
    /// in each axis.
    pub search_fraction: f64,
    /// Checkpoint spacing along the route, metres (informative).
    pub spacing_m: f64,
    /// The representations of the structural image each method runs on:
    /// the ensemble's members are `methods` × these (docs/design.md §10).
    pub representations: Vec<Representation>,
    /// The methods that also run on orientation (those of `methods` among
    /// them; [`DEFAULT_ORIENTATION_METHODS`]).
    #[serde(default = "default_orientation_methods")]
    pub orientation_methods: Vec<Method>,
    /// Samples per structural pixel of the fine image kept for the metric
    /// fix (2..=8; [`DEFAULT_FINE_FACTOR`]): its ground sampling distance is
    /// [`BaseParams::window_pixel_m`] / this, whatever the map's own.
    pub fine_factor: usize,
    /// Where the references came from, the band and the value stretch they
    /// were read with, and the checkpoints' names.
    #[serde(default)]
    pub source: ReferenceSource,
}

/// What the references of a base were made from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceKind {
    /// Cut from a map at checkpoints along a route.
    #[default]
    Route,
    /// Cut from a map at checkpoints listed by the user.
    Checkpoints,
    /// The preliminary flight's own frames, geometrically corrected.
    Flight,
}

/// Where a base's references came from and how their values were read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceSource {
    /// Route, listed checkpoints, or flight.
    pub kind: SourceKind,
    /// File name of the map (route, checkpoints) or of the flight's CSV
    /// (informative).
    pub file: String,
    /// The band the references were read from, as given (`3`, `r`, `nir`
    /// …); `None`: gray, or the luma of a colour raster.
    pub band: Option<String>,
    /// The stretch that made their grey levels from the raster's samples
    /// (a TIFF map's, or the flight frames' when they have more than 8
    /// bits): frames of more than 8 bits read for this base go through it
    /// too.
    pub stretch: Option<Stretch>,
    /// The checkpoints' names in sequence order, or empty when unnamed.
    pub names: Vec<String>,
    /// File names of the appearance maps whose footprints entered the
    /// adequacy families as band swaps
    /// ([`super::ReferenceBase::build_with_appearance`]; informative).
    pub appearance: Vec<String>,
    /// (lat, lon) of local (0, 0) when the base was made from a lat/lon
    /// flight without a map.
    pub origin_lat_lon: Option<[f64; 2]>,
}

impl BaseParams {
    /// Parameters for a camera of `frame_px` = (width, height) pixels with
    /// field of view `hfov_deg` at `altitude_m`: base GSD = the camera's GSD
    /// at that altitude, central working area 70 % of the frame, N = 32,
    /// search ±20 % of the footprint, the [`DEFAULT_METHODS`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for an invalid camera or altitude.
    pub fn new(hfov_deg: f64, frame_px: (usize, usize), altitude_m: f64) -> Result<Self> {
        let camera = Camera::new(hfov_deg, frame_px.0, frame_px.1)?;
        let gsd = camera.gsd_m(altitude_m)?;
        let mut signal = SignalConfig {
            gsd_m: Some(gsd),
            ..SignalConfig::default()
        };
        signal.working_area.fraction = 0.7;
        Ok(BaseParams {
            signal,
            method_config: MethodConfig::default(),
            methods: DEFAULT_METHODS.to_vec(),
            hfov_deg,
            frame_width_px: frame_px.0,
            frame_height_px: frame_px.1,
            altitude_m,
            search_fraction: 0.2,
            spacing_m: 0.0,
            fine_factor: DEFAULT_FINE_FACTOR,
            representations: DEFAULT_REPRESENTATIONS.to_vec(),
            orientation_methods: default_orientation_methods(),
            source: ReferenceSource::default(),
        })
    }

    /// Checks every field (and those of the signal and method configs).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        self.signal.validate()?;
        self.method_config.validate()?;
        Camera::new(self.hfov_deg, self.frame_width_px, self.frame_height_px)?;
        if !(self.altitude_m.is_finite() && self.altitude_m > 0.0) {
            return Err(Error::invalid(
                "altitude_m",
                self.altitude_m,
                "must be positive and finite",
            ));
        }
        if self.signal.gsd_m.is_none() {
            return Err(Error::invalid(
                "signal.gsd_m",
                "none",
                "a reference base needs a fixed ground sampling distance",
            ));
        }
        if self.methods.is_empty() {
            return Err(Error::invalid("methods", "[]", "name at least one method"));
        }
        if self.signal.normalization != Normalization::ZScore
            || self.signal.quantization_levels.is_some()
            || self.signal.working_area.shape != AreaShape::Square
        {
            return Err(Error::invalid(
                "signal",
                "normalization/quantization/shape",
                "a reference base supports z-score normalisation, no quantisation and a square working area (windows are re-normalised by z-score)",
            ));
        }
        if !(self.search_fraction.is_finite() && (0.0..=0.45).contains(&self.search_fraction)) {
            return Err(Error::invalid(
                "search_fraction",
                self.search_fraction,
                "must be in [0, 0.45] of the footprint",
            ));
        }
        if self.representations.is_empty() {
            return Err(Error::invalid(
                "representations",
                "[]",
                "name at least one representation",
            ));
        }
        for (i, r) in self.representations.iter().enumerate() {
            if self.representations[..i].contains(r) {
                return Err(Error::invalid(
                    "representations",
                    r.code(),
                    "each representation once",
                ));
            }
        }
        if !(2..=8).contains(&self.fine_factor) {
            return Err(Error::invalid(
                "fine_factor",
                self.fine_factor,
                "must be 2..=8 samples per structural pixel",
            ));
        }
        if let Some(s) = &self.source.stretch {
            s.validate()?;
        }
        // The fine side in f64 first (R = search_fraction · N / fraction):
        // a tiny working-area fraction would overflow the sizes.
        let n = self.signal.size as f64;
        let r = (self.search_fraction * n / self.signal.working_area.fraction).ceil();
        let fine = self.fine_factor as f64 * (n + 2.0 * r);
        if fine.is_nan() || fine > MAX_FINE_PX as f64 {
            return Err(Error::invalid(
                "signal.working_area.fraction",
                self.signal.working_area.fraction,
                format!(
                    "gives a fine image of {fine:.0}² px, over {MAX_FINE_PX}² (search_fraction {} of N = {})",
                    self.search_fraction, self.signal.size
                ),
            ));
        }
        Ok(())
    }

    /// Base ground sampling distance, metres per pixel.
    pub fn gsd_m(&self) -> f64 {
        self.signal.gsd_m.unwrap_or(f64::NAN)
    }

    /// Window side N (pixels of the structural image).
    pub fn window_px(&self) -> usize {
        self.signal.size
    }

    /// Side of the query's working area at the base GSD, pixels (`Lf`).
    pub fn working_px(&self) -> usize {
        let side = self.frame_width_px.min(self.frame_height_px) as f64;
        ((self.signal.working_area.fraction * side).round() as usize).max(1)
    }

    /// Working area side, metres.
    pub fn working_m(&self) -> f64 {
        self.signal.working_area.fraction
            * self.frame_width_px.min(self.frame_height_px) as f64
            * self.gsd_m()
    }

    /// Metres per structural (N-scale) pixel.
    pub fn window_pixel_m(&self) -> f64 {
        self.working_m() / self.signal.size as f64
    }

    /// Search radius R in structural pixels: ⌈search_fraction · footprint /
    /// N-pixel⌉.
    pub fn search_radius_px(&self) -> usize {
        let footprint = self.frame_width_px.min(self.frame_height_px) as f64 * self.gsd_m();
        (self.search_fraction * footprint / self.window_pixel_m() - 1e-9)
            .ceil()
            .max(0.0) as usize
    }

    /// Side M = N + 2R of the stored structural image.
    pub fn structural_px(&self) -> usize {
        self.signal.size + 2 * self.search_radius_px()
    }

    /// The ensemble's members: [`BaseParams::methods`] on brightness and
    /// [`BaseParams::orientation_methods`] on orientation, for each of
    /// [`BaseParams::representations`] ([`Member::select`]).
    pub fn members(&self) -> Vec<Member> {
        Member::select(
            &self.methods,
            &self.orientation_methods,
            &self.representations,
        )
    }

    /// Whether the orientation representation is used.
    pub fn uses_orientation(&self) -> bool {
        self.members()
            .iter()
            .any(|m| m.representation == Representation::Orientation)
    }

    /// Side of the fine image, pixels: [`BaseParams::fine_factor`] ×
    /// [`BaseParams::structural_px`].
    pub fn fine_px(&self) -> usize {
        self.fine_factor * self.structural_px()
    }

    /// Side of the query's working area at the fine image's sampling,
    /// pixels: [`BaseParams::fine_factor`] × N.
    pub fn fine_working_px(&self) -> usize {
        self.fine_factor * self.window_px()
    }

    /// Ground sampling distance of the fine image, metres per pixel.
    pub fn fine_gsd_m(&self) -> f64 {
        self.window_pixel_m() / self.fine_factor as f64
    }

    /// Side of the reference cut from the map at build time, at the base
    /// GSD, pixels: the ground of the structural image.
    pub fn reference_px(&self) -> usize {
        (self.structural_px() as f64 * self.window_pixel_m() / self.gsd_m()).round() as usize
    }
}
