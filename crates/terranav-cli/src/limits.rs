//! The input-limit flags, global to every subcommand: the pixel budgets of
//! `terranav::io::limits` (a guard against decompression bombs), set once
//! before any file is read.

use terranav::io::limits::{
    DEFAULT_MAX_FRAME_PIXELS, DEFAULT_MAX_MAP_PIXELS, InputLimits, set_input_limits,
};

/// Pixel budgets of the images decoded.
#[derive(clap::Args, Debug)]
pub struct LimitArgs {
    /// Largest camera frame decoded (PNG, JPEG, TIFF), in megapixels of
    /// declared width × height, checked from the file's header before
    /// decoding [default: 100].
    #[arg(long, value_name = "MPX", global = true, value_parser = parse_mpx)]
    pub max_frame_mpx: Option<u64>,
    /// Largest map read whole (PNG, JPEG, GeoTIFF), in megapixels of
    /// declared width × height, checked before decoding [default: 268.4,
    /// a 16384² map].
    #[arg(long, value_name = "MPX", global = true, value_parser = parse_mpx)]
    pub max_map_mpx: Option<u64>,
}

impl LimitArgs {
    /// Puts the budgets in force for this process.
    pub fn apply(&self) {
        set_input_limits(InputLimits {
            max_frame_pixels: self.max_frame_mpx.unwrap_or(DEFAULT_MAX_FRAME_PIXELS),
            max_map_pixels: self.max_map_mpx.unwrap_or(DEFAULT_MAX_MAP_PIXELS),
            ..InputLimits::DEFAULT
        });
    }
}

/// Megapixels (positive, finite) → pixels.
fn parse_mpx(text: &str) -> Result<u64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v <= 1e9 => Ok((v * 1e6).round().max(1.0) as u64),
        _ => Err(format!(
            "{text:?} is not a pixel budget: expected megapixels > 0 (e.g. 100)"
        )),
    }
}
