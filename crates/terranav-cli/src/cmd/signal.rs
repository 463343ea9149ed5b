//! `terranav signal`: one frame → its structural signal S(t) (paper eq. 1).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use terranav::io::plot::{LineChart, Series};
use terranav::{Linearization, Signal};

use super::geometry::GeometryArgs;
use crate::config::PipelineConfig;
use crate::out::outln;

/// Turn a frame into its structural signal S(t) = 𝔍{C_s(x, y)} (paper eq. 1).
///
/// The frame (PNG, JPEG or TIFF, 8/16-bit or float) goes through the
/// preprocessing of §3.2: BT.601 grayscale C(x, y), noise suppression,
/// geometric correction (with --heading-deg, --altitude-m, --hfov-deg), the
/// working area (informative region), scaling to N×N, brightness
/// normalisation (zero mean, unit variance) and optional quantisation, giving
/// C_s(x, y). The linearisation operator 𝔍 then reads C_s out as a
/// one-dimensional signal, written as CSV (`t,s`) and optionally plotted
/// (the paper's Fig. 5).
#[derive(clap::Args)]
pub struct Args {
    /// The frame: PNG, JPEG or TIFF.
    #[arg(value_name = "IMAGE")]
    pub image: PathBuf,
    /// Pipeline configuration (TOML; `terranav config` prints the defaults).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Linearisation operator 𝔍: raster (row-major), snake (boustrophedon, no
    /// jumps at row ends), hilbert (Hilbert curve, keeps 2-D neighbours close)
    /// or profiles (row means then column means: shifts of the frame become
    /// shifts of the signal).
    #[arg(long, value_name = "OP", default_value = "snake")]
    pub linearize: Linearization,
    /// Side N of the scaled working area C_s (N×N); overrides the
    /// configuration (default 32).
    #[arg(long, value_name = "N")]
    pub size: Option<usize>,
    #[command(flatten)]
    pub geometry: GeometryArgs,
    #[command(flatten)]
    pub band: super::BandArg,
    /// Output CSV with columns t,s (written atomically).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Also draw S(t) as a PNG line chart.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Runs `terranav signal`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut config = PipelineConfig::load(args.config.as_deref())?;
    if let Some(size) = args.size {
        config.signal.size = size;
    }
    config.validate(args.config.as_deref())?;
    let view = args.geometry.view()?;
    let signal = super::frame_signal(
        &args.image,
        &config,
        view.as_ref(),
        &args.band.frames(),
        args.linearize,
    )?;

    let name = args
        .image
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let title = format!("Structural signal S(t) of {name} ({})", args.linearize);
    write_signal(&signal, &args.out, args.plot.as_deref(), &title)?;
    outln!(
        "{}: {} samples ({}, N = {}) written to {}",
        args.image.display(),
        signal.len(),
        args.linearize,
        config.signal.size,
        args.out.display()
    )?;
    Ok(())
}

/// Writes `signal` as `t,s` CSV to `csv` and, with `plot`, as a PNG line
/// chart titled `title` (both atomically).
pub fn write_signal(
    signal: &Signal,
    csv: &Path,
    plot: Option<&Path>,
    title: &str,
) -> anyhow::Result<()> {
    let mut text = String::from("t,s\n");
    for (t, s) in signal.values().iter().enumerate() {
        writeln!(text, "{t},{s}").expect("writing to a String cannot fail");
    }
    terranav::io::write_atomic(csv, text.as_bytes())?;
    if let Some(plot) = plot {
        let chart = LineChart {
            title: title.to_string(),
            x_label: "t (sample)".into(),
            y_label: "S(t) (normalised brightness)".into(),
            series: vec![Series {
                name: String::new(),
                points: signal
                    .values()
                    .iter()
                    .enumerate()
                    .map(|(t, &s)| (t as f64, s))
                    .collect(),
            }],
        };
        terranav::io::plot::line_chart(plot, &chart)
            .with_context(|| format!("cannot plot {}", plot.display()))?;
    }
    Ok(())
}
