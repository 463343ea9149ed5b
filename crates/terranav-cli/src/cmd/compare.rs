//! `terranav compare`: D_k(reference, image) for each method and image (the
//! layout of the paper's Table 5).

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use terranav::adequacy::AdequacyConfig;
use terranav::method::{Member, PerMember};
use terranav::{Features, Method, Methods};

use super::geometry::GeometryArgs;
use crate::config::PipelineConfig;
use crate::out::{out, outln};

/// Compare images with a reference by the recognition methods.
///
/// Each image and the reference become structural signals (see `terranav
/// signal`), each method with its own linearisation (FT on the raster, DTW and
/// DDTW on projection profiles, AM, DM and WT on the snake; set per method in
/// the configuration). The table gives D_k(reference, image): one row per
/// method, one column L_1, L_2, … per image, as the paper's Table 5. Smaller
/// is more similar; 0 means identical signals. Distances of different
/// methods are in different units: compare along a row, not down a column.
///
/// With two or more methods, a last row "adaptive" gives the integral
/// recognition metric D_A = Σ w_k D_k / s_k (eq. 5): the weights w_k (eq. 6)
/// and the scales s_k come from the adequacy of the methods for the
/// reference's own landscape, measured on its artificial families (as
/// `terranav adequacy REFERENCE` prints them).
#[derive(clap::Args)]
pub struct Args {
    /// The reference image (a checkpoint's reference R).
    #[arg(value_name = "REFERENCE")]
    pub reference: PathBuf,
    /// The images to compare with it (current frames S_cur).
    #[arg(value_name = "IMAGE", required = true)]
    pub images: Vec<PathBuf>,
    /// Recognition methods: all, or a comma-separated list of am (amplitude),
    /// dm (derivative), dtw, ddtw (derivative DTW), ft (Fourier), wt
    /// (wavelet).
    #[arg(long, value_name = "LIST", default_value = "all")]
    pub methods: String,
    /// Pipeline configuration (TOML; `terranav config` prints the defaults).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Geometry of the images (applied to the reference and every image).
    #[command(flatten)]
    pub geometry: GeometryArgs,
    /// The band of the reference and every image.
    #[command(flatten)]
    pub band: super::BandArg,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Leave out the adaptive row (skips the adequacy assessment).
    #[arg(long)]
    pub no_adaptive: bool,
}

#[derive(Serialize)]
struct Report {
    reference: PathBuf,
    images: Vec<PathBuf>,
    rows: Vec<Row>,
}

#[derive(Serialize)]
struct Row {
    method: &'static str,
    distances: Vec<f64>,
    /// Weight w_k in the adaptive row (eq. 6), when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    weight: Option<f64>,
}

/// Runs `terranav compare`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let config = PipelineConfig::load(args.config.as_deref())?;
    let methods_used = terranav::method::parse_methods(&args.methods).context("--methods")?;
    let methods = Methods::new(&config.methods)?;
    let view = args.geometry.view()?;
    let options = args.band.frames();

    let prepare = |path: &PathBuf| -> anyhow::Result<Vec<Features>> {
        let cs = super::frame_structural_image(path, &config, view.as_ref(), &options)?;
        Ok(methods_used
            .iter()
            .map(|&m| {
                let signal = terranav::Signal::linearize(&cs, *config.signal.linearization.get(m));
                methods.get(m).prepare(&signal)
            })
            .collect())
    };
    let reference = prepare(&args.reference)?;
    let images = args
        .images
        .iter()
        .map(prepare)
        .collect::<anyhow::Result<Vec<_>>>()?;

    let mut rows: Vec<Row> = methods_used
        .iter()
        .enumerate()
        .map(|(i, &m)| Row {
            method: m.label(),
            distances: images
                .iter()
                .map(|f| methods.get(m).distance(&reference[i], &f[i]))
                .collect(),
            weight: None,
        })
        .collect();
    if methods_used.len() > 1 && !args.no_adaptive {
        let (adaptive, weights) = adaptive_row(
            &args.reference,
            &options,
            &config,
            &methods,
            &methods_used,
            &rows,
        )?;
        for (row, (_, w)) in rows.iter_mut().zip(&weights) {
            row.weight = Some(*w);
        }
        rows.push(adaptive);
    }
    let report = Report {
        reference: args.reference.clone(),
        images: args.images.clone(),
        rows,
    };
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?)?;
    } else {
        print_table(&report)?;
    }
    Ok(())
}

/// The "adaptive" row: D_A of eq. (5) with the adequacy of the reference's
/// landscape (global weights and scales of its artificial families).
fn adaptive_row(
    reference: &std::path::Path,
    options: &terranav::io::frame::FrameOptions,
    config: &PipelineConfig,
    methods: &Methods,
    methods_used: &[Method],
    rows: &[Row],
) -> anyhow::Result<(Row, Vec<(Member, f64)>)> {
    let frame = terranav::io::frame::read_gray_with(reference, options)?;
    let base = terranav::family::square_base(&frame, super::adequacy::DEFAULT_BASE_PX)?;
    let adequacy = AdequacyConfig {
        methods: methods_used.to_vec(),
        ..AdequacyConfig::default()
    };
    let profile = terranav::adequacy::assess(&base, &config.signal, methods, &adequacy)
        .with_context(|| format!("adequacy of the methods for {}", reference.display()))?;
    let ensemble = profile.ensemble();
    let distances = (0..rows[0].distances.len())
        .map(|j| {
            let mut per_method = PerMember::<Option<f64>>::from_fn(|_| None);
            for (row, &m) in rows.iter().zip(methods_used) {
                *per_method.get_mut(m) = Some(row.distances[j]);
            }
            ensemble.distance(&per_method)
        })
        .collect::<terranav::Result<Vec<f64>>>()?;
    Ok((
        Row {
            method: "adaptive",
            distances,
            weight: None,
        },
        ensemble.weights,
    ))
}

fn print_table(report: &Report) -> Result<(), crate::out::StdoutError> {
    outln!("Reference: {}", report.reference.display())?;
    for (i, image) in report.images.iter().enumerate() {
        outln!("L_{}: {}", i + 1, image.display())?;
    }
    outln!()?;
    out!("{:<8}", "Method")?;
    for i in 0..report.images.len() {
        out!(" {:>12}", format!("L_{}", i + 1))?;
    }
    outln!()?;
    for row in &report.rows {
        out!("{:<8}", row.method)?;
        for d in &row.distances {
            out!(" {:>12}", format_distance(*d))?;
        }
        if let Some(w) = row.weight {
            out!("   w = {w:.3}")?;
        }
        outln!()?;
    }
    Ok(())
}

/// Five significant digits, as the paper's tables.
pub fn format_distance(d: f64) -> String {
    if d == 0.0 {
        return "0".into();
    }
    let digits = (4 - d.abs().log10().floor() as i32).clamp(0, 8) as usize;
    format!("{d:.digits$}")
}
