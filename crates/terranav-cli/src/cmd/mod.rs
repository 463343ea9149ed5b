//! One module per subcommand: its `Args` (clap) and its `run`.

use std::path::Path;

use anyhow::Context;
use terranav::io::frame::FrameOptions;
use terranav::io::tiff::Band;
use terranav::{GrayImage, Linearization, Signal, ViewGeometry};

use crate::config::PipelineConfig;

pub mod adequacy;
pub mod base;
pub mod compare;
pub mod config;
pub mod demo;
pub mod eval;
pub mod geometry;
pub mod identify;
pub mod locate;
pub mod paper;
pub mod pose;
pub mod run;
pub mod signal;
pub mod simulate;

/// `--band` of the commands that read a map or frames.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct BandArg {
    /// Band to read: a 1-based index, or r, g, b, nir, grey by the file's
    /// colour interpretation (default: the gray band, or the BT.601 luma of
    /// a colour image; grey of a colour image is its luma).
    #[arg(long, value_name = "N|r|g|b|nir|grey")]
    pub band: Option<Band>,
}

impl BandArg {
    /// Frame options with this band and no stretch.
    pub fn frames(&self) -> FrameOptions {
        FrameOptions {
            band: self.band.clone(),
            stretch: None,
        }
    }
}

/// The reliability threshold of a command: `--min-reliability` when given,
/// else the base's threshold calibrated on decoys, else the library's
/// default (0.15).
pub fn min_reliability(flag: Option<f64>, base: &terranav::io::base::ReferenceBase) -> f64 {
    flag.or(base.calibrated_threshold())
        .unwrap_or(terranav::localization::DEFAULT_MIN_RELIABILITY)
}

/// Reads a frame and runs §3.2 on it: the scaled working area C_s.
pub fn frame_structural_image(
    path: &Path,
    config: &PipelineConfig,
    view: Option<&ViewGeometry>,
    options: &FrameOptions,
) -> anyhow::Result<GrayImage> {
    let frame = terranav::io::frame::read_gray_with(path, options)?;
    terranav::imagery::structural_image(&frame, &config.signal, view)
        .with_context(|| format!("frame {}", path.display()))
}

/// Reads a frame and makes its structural signal with the operator `op`.
pub fn frame_signal(
    path: &Path,
    config: &PipelineConfig,
    view: Option<&ViewGeometry>,
    options: &FrameOptions,
    op: Linearization,
) -> anyhow::Result<Signal> {
    Ok(Signal::linearize(
        &frame_structural_image(path, config, view, options)?,
        op,
    ))
}
