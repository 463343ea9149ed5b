//! `terranav identify`: does adequacy predict accuracy? Top-1 identification
//! rates of the single methods and of the adaptive ensemble.

use std::path::PathBuf;

use anyhow::Context;
use terranav::adequacy::evaluation::{Evaluation, evaluate};
use terranav::adequacy::{AdequacyConfig, Alpha, CriterionNormalization};
use terranav::method::parse_methods;

use super::adequacy::{DEFAULT_BASE_PX, family_kind, pipeline};
use crate::out::{out, outln};

/// Identify perturbed members of several landscapes among their bases, by
/// each single method and by the adaptive ensemble (eq. 5), and compare the
/// methods' ranking by Φ with their ranking by measured identification rate.
///
/// Each image is split into `--tiles`×`--tiles` square tiles (its centre
/// square), each area-resampled to `--base-px`: every tile is one landscape
/// (one candidate). Each tile is assessed as `terranav adequacy` does; its
/// 18 test queries (shifts of 3–8 px, rotation, scale, gamma, noise, blur,
/// elastic distortion, two combinations) use other strengths and seeds than
/// the assessment.
#[derive(clap::Args)]
pub struct Args {
    /// The images (two or more landscapes in all).
    #[arg(required = true)]
    pub images: Vec<PathBuf>,
    /// Tiles per side of each image.
    #[arg(long, default_value_t = 2)]
    pub tiles: usize,
    /// Family steps h of the assessment.
    #[arg(long, default_value = "2,4", value_delimiter = ',')]
    pub steps: Vec<f64>,
    /// Members on each side.
    #[arg(long, default_value_t = 5)]
    pub n: usize,
    /// Shift direction of the assessment families: x, y or xy.
    #[arg(long, default_value = "x")]
    pub axis: String,
    /// Methods.
    #[arg(long, default_value = "all")]
    pub methods: String,
    /// The α settings to compare (`;`-separated; each a1,..,a5 or paper or
    /// project).
    #[arg(long, default_value = "paper;project")]
    pub alpha: String,
    /// Normalisation of the criteria: sum or max.
    #[arg(long, default_value = "sum")]
    pub normalization: String,
    /// Side of each tile after resampling, pixels.
    #[arg(long, default_value_t = DEFAULT_BASE_PX)]
    pub base_px: usize,
    /// Side N of C_s (default: the configuration's, 32).
    #[arg(long)]
    pub size: Option<usize>,
    /// Pipeline configuration file (TOML, see `terranav config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the evaluation as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `terranav identify`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.tiles == 0 {
        anyhow::bail!("invalid --tiles 0: need at least one tile per side");
    }
    let alphas = args
        .alpha
        .split(';')
        .map(Alpha::parse)
        .collect::<Result<Vec<_>, _>>()?;
    let config = AdequacyConfig {
        steps: args.steps.clone(),
        n: args.n,
        kind: family_kind("shift", &args.axis, args.seed)?,
        methods: parse_methods(&args.methods)?,
        alpha: alphas[0],
        normalization: args.normalization.parse::<CriterionNormalization>()?,
        seed: args.seed,
        ..AdequacyConfig::default()
    };
    let (signal, methods) = pipeline(args.config.as_deref(), args.size)?;
    let mut bases = Vec::new();
    for path in &args.images {
        let image = terranav::io::frame::read_gray(path)
            .with_context(|| format!("cannot load {}", path.display()))?;
        let side = image.width().min(image.height()) / args.tiles;
        let (x0, y0) = (
            (image.width() - side * args.tiles) / 2,
            (image.height() - side * args.tiles) / 2,
        );
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for ty in 0..args.tiles {
            for tx in 0..args.tiles {
                let tile =
                    terranav::family::crop(&image, x0 + tx * side, y0 + ty * side, side, side)?;
                bases.push((
                    format!("{stem}[{tx},{ty}]"),
                    terranav::family::square_base(&tile, args.base_px)?,
                ));
            }
        }
    }
    let eval = evaluate(&bases, &signal, &methods, &config, &alphas)?;
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&eval)?)?;
        return Ok(());
    }
    print_evaluation(&eval)?;
    Ok(())
}

fn print_evaluation(e: &Evaluation) -> Result<(), crate::out::StdoutError> {
    outln!(
        "{} landscapes × {} queries = {} queries; candidates: the {} base windows",
        e.landscapes.len(),
        e.queries_per_landscape,
        e.queries,
        e.landscapes.len()
    )?;
    for (name, why) in &e.skipped {
        outln!("skipped {name}: {why}")?;
    }
    outln!("\ntop-1 identification rate")?;
    outln!("{:<34}{:>9}{:>9}  weights", "recogniser", "correct", "rate")?;
    for (m, c) in &e.single {
        outln!("{:<34}{:>9}{:>8.1}%", m.label(), c, 100.0 * e.rate(*c))?;
    }
    for r in &e.ensembles {
        let alpha = r.alpha.map_or(String::new(), |a| format!(", α = {a}"));
        let w: Vec<String> = r
            .weights
            .iter()
            .map(|(m, w)| format!("{}={w:.3}", m.code()))
            .collect();
        outln!(
            "{:<34}{:>9}{:>8.1}%  {}",
            format!("{}{}", r.name, if alpha.is_empty() { "" } else { " *" }),
            r.correct,
            100.0 * e.rate(r.correct),
            w.join(" ")
        )?;
        if !alpha.is_empty() {
            outln!("{:<34}    {}", "", alpha.trim_start_matches(", "))?;
        }
    }
    outln!("\nranking of the methods (best first)")?;
    let rate: Vec<String> = e.rate_ranking.iter().map(|m| m.label()).collect();
    outln!(
        "{:<40}{}",
        "by measured identification rate",
        rate.join(" > ")
    )?;
    for r in &e.phi_rankings {
        let by: Vec<String> = r
            .ranking
            .iter()
            .map(|m| {
                let phi = r
                    .mean_phi
                    .iter()
                    .find(|p| p.0 == *m)
                    .map_or(f64::NAN, |p| p.1);
                format!("{} ({phi:.3})", m.label())
            })
            .collect();
        outln!(
            "{:<40}{}",
            format!("by mean Φ, α = {}", r.alpha),
            by.join(" < ")
        )?;
        let sel: Vec<String> = r
            .selected_count
            .iter()
            .filter(|s| s.1 > 0)
            .map(|(m, c)| format!("{}×{c}", m.label()))
            .collect();
        outln!("{:<40}{}", "  M* per landscape", sel.join(", "))?;
        outln!(
            "{:<40}{:.2}",
            "  Spearman ρ(−Φ, rate)",
            r.spearman_with_rate
        )?;
    }
    outln!("\nper landscape: queries identified by each method, and M* (first α)")?;
    out!("{:<36}", "landscape")?;
    for (m, _) in &e.single {
        out!("{:>6}", m.label())?;
    }
    outln!("{:>6}", "M*")?;
    for ((name, row), p) in e.landscapes.iter().zip(&e.per_landscape).zip(&e.profiles) {
        out!("{name:<36}")?;
        for c in row {
            out!("{c:>6}")?;
        }
        outln!("{:>6}", p.selected.label())?;
    }
    Ok(())
}
