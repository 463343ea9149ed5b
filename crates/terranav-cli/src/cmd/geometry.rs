//! Options shared by the commands that read camera frames: the viewing
//! geometry used for geometric correction.

use anyhow::bail;
use terranav::ViewGeometry;

/// Geometric correction (paper §3.2): rotate the frame to north-up by the
/// heading and resample it to the configured ground sampling distance from the
/// altitude above ground and the camera's horizontal field of view. Without
/// these options the frame is taken as north-up at its own resolution.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct GeometryArgs {
    /// Heading of the camera's up axis, degrees clockwise from north.
    #[arg(long, value_name = "D", allow_hyphen_values = true)]
    pub heading_deg: Option<f64>,
    /// Altitude above ground, metres (with --hfov-deg, gives the frame's
    /// ground sampling distance 2·H·tan(F/2)/width).
    #[arg(long, value_name = "H")]
    pub altitude_m: Option<f64>,
    /// Horizontal field of view of the camera, degrees.
    #[arg(long, value_name = "F")]
    pub hfov_deg: Option<f64>,
    /// Roll, degrees (small angles; corrected by a homography).
    #[arg(
        long,
        value_name = "R",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub roll_deg: f64,
    /// Pitch, degrees (small angles; corrected by a homography).
    #[arg(
        long,
        value_name = "P",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub pitch_deg: f64,
}

impl GeometryArgs {
    /// The viewing geometry, or `None` when no correction was asked for.
    pub fn view(&self) -> anyhow::Result<Option<ViewGeometry>> {
        match (self.heading_deg, self.altitude_m, self.hfov_deg) {
            (None, None, None) if self.roll_deg == 0.0 && self.pitch_deg == 0.0 => Ok(None),
            (Some(heading_deg), Some(altitude_m), Some(hfov_deg)) => Ok(Some(ViewGeometry {
                heading_deg,
                altitude_m,
                hfov_deg,
                roll_deg: self.roll_deg,
                pitch_deg: self.pitch_deg,
            })),
            _ => bail!(
                "geometric correction needs all of --heading-deg, --altitude-m and --hfov-deg \
                 (roll and pitch are optional)"
            ),
        }
    }
}
