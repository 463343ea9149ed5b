//! `terranav adequacy`: the adequacy of the recognition methods for one
//! landscape (paper §3.3–3.5, Tables 1–4).

use std::path::{Path, PathBuf};

use crate::out::{out, outln};
use anyhow::Context;
use terranav::adequacy::{self, AdequacyConfig, AdequacyProfile, Alpha, CriterionNormalization};
use terranav::family::{FamilyKind, ShiftAxis, ShiftMode};
use terranav::method::parse_methods;
use terranav::{GrayImage, Methods, SignalConfig};

/// Side of the square base an assessment resamples the image's centre to,
/// pixels (shift steps are in these pixels).
pub const DEFAULT_BASE_PX: usize = 96;

/// Measure how well each recognition method behaves on artificial families
/// of one image, and select and weight the methods by that adequacy.
///
/// Prints, for each step, C1 uniformity, C2 symmetry and C3 convergence rate
/// per method (the paper's Tables 1–2), the sensitivity coefficients u_1,
/// u_2, u_3, u_k (Table 3), the per-criterion weights (Table 4), the
/// project's C5 discrimination, Φ_k (eq. 3), M* (eq. 4) and w_k (eq. 6).
/// Every criterion is lower-is-better.
#[derive(clap::Args)]
pub struct Args {
    /// The base image (PNG, JPEG or TIFF).
    pub image: PathBuf,
    /// Family steps h, strictly increasing (pixels of the base for shifts).
    #[arg(long, default_value = "2,4", value_delimiter = ',')]
    pub steps: Vec<f64>,
    /// Members on each side of the base (j = 1..n).
    #[arg(long, default_value_t = 5)]
    pub n: usize,
    /// Shift direction: x, y or xy (diagonal).
    #[arg(long, default_value = "x")]
    pub axis: String,
    /// Family transformation: shift, circular (refused), rotation (step in
    /// degrees), scale (step as a fraction), brightness (gamma step), noise
    /// (σ step), blur (σ step, pixels), elastic (amplitude step, pixels).
    #[arg(long, default_value = "shift")]
    pub transform: String,
    /// Methods to compare: a comma-separated list of am, dm, dtw, ddtw, ft,
    /// wt, or all.
    #[arg(long, default_value = "all")]
    pub methods: String,
    /// Criterion weights α of eq. (3): a1,a2,a3,a4[,a5], or `paper`
    /// (0.25 ×4, 0) or `project` (the measured default).
    #[arg(long, default_value = "project", allow_hyphen_values = true)]
    pub alpha: String,
    /// Normalisation of each criterion across methods: sum or max.
    #[arg(long, default_value = "sum")]
    pub normalization: String,
    /// ε of eq. (6).
    #[arg(long, default_value_t = adequacy::DEFAULT_EPSILON)]
    pub epsilon: f64,
    /// Side of the square base, pixels: the image's centre square is
    /// area-resampled to it (0 keeps the image as it is).
    #[arg(long, default_value_t = DEFAULT_BASE_PX)]
    pub base_px: usize,
    /// Side N of the structural image C_s (default: the configuration's, 32).
    #[arg(long)]
    pub size: Option<usize>,
    /// Pipeline configuration file (TOML, see `terranav config`).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Skip C5 discrimination (then α_5 must be 0).
    #[arg(long)]
    pub no_c5: bool,
    /// Seed of the random perturbations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print the whole profile as JSON instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Write PNG charts (distance against shift per method and step, Φ_k)
    /// into this directory.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Parses `--transform` and `--axis`.
pub fn family_kind(transform: &str, axis: &str, seed: u64) -> anyhow::Result<FamilyKind> {
    let axis: ShiftAxis = axis.parse()?;
    Ok(match transform.trim().to_ascii_lowercase().as_str() {
        "shift" => FamilyKind::Shift {
            axis,
            mode: ShiftMode::Crop,
        },
        "circular" => FamilyKind::Shift {
            axis,
            mode: ShiftMode::Circular,
        },
        "rotation" => FamilyKind::Rotation,
        "scale" => FamilyKind::Scale,
        "brightness" => FamilyKind::Brightness,
        "noise" => FamilyKind::Noise { seed },
        "blur" => FamilyKind::Blur,
        "elastic" => FamilyKind::Elastic { seed },
        other => anyhow::bail!(
            "invalid --transform {other:?}: expected shift, circular, rotation, scale, brightness, noise, blur or elastic"
        ),
    })
}

/// Reads an image and makes the square base of an assessment: the centre
/// square of the image, area-resampled to `base_px` (0: unchanged).
pub fn load_base(path: &Path, base_px: usize) -> anyhow::Result<(GrayImage, GrayImage)> {
    let image = terranav::io::frame::read_gray(path)?;
    Ok((terranav::family::square_base(&image, base_px)?, image))
}

/// The pipeline of an assessment: the configuration file's (or the
/// default) signal configuration with `size` overriding N, validated, and its
/// configured methods.
pub fn pipeline(
    config: Option<&Path>,
    size: Option<usize>,
) -> anyhow::Result<(SignalConfig, Methods)> {
    let pipeline = crate::config::PipelineConfig::load(config)?;
    let signal = SignalConfig {
        size: size.unwrap_or(pipeline.signal.size),
        ..pipeline.signal
    };
    signal.validate()?;
    Ok((signal, Methods::new(&pipeline.methods)?))
}

/// Runs `terranav adequacy`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let methods_list = parse_methods(&args.methods)?;
    let config = AdequacyConfig {
        steps: args.steps.clone(),
        n: args.n,
        kind: family_kind(&args.transform, &args.axis, args.seed)?,
        methods: methods_list,
        representations: AdequacyConfig::default().representations,
        orientation_methods: AdequacyConfig::default().orientation_methods,
        alpha: Alpha::parse(&args.alpha)?,
        normalization: args.normalization.parse::<CriterionNormalization>()?,
        epsilon: args.epsilon,
        discrimination: !args.no_c5,
        margin_px: None,
        seed: args.seed,
    };
    config.validate()?;
    let (signal, methods) = pipeline(args.config.as_deref(), args.size)?;
    let (base, original) = load_base(&args.image, args.base_px)
        .with_context(|| format!("cannot load {}", args.image.display()))?;
    let profile = adequacy::assess(&base, &signal, &methods, &config)
        .with_context(|| format!("adequacy of {}", args.image.display()))?;
    if let Some(dir) = &args.plot {
        plot(dir, &profile)?;
    }
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&profile)?)?;
        return Ok(());
    }
    outln!(
        "{}: {}×{} px, base {}×{} px (centre square, area-resampled), {}",
        args.image.display(),
        original.width(),
        original.height(),
        base.width(),
        base.height(),
        describe_windows(&profile),
    )?;
    print_profile(&profile)?;
    Ok(())
}

fn describe_windows(p: &AdequacyProfile) -> String {
    let kind = match p.kind {
        FamilyKind::Shift { axis, .. } => format!("shift along {axis}"),
        other => format!("{other:?}").to_lowercase(),
    };
    match p.windows {
        Some(w) => format!(
            "members {}×{} px windows, margin {} px, {kind}, n = {}",
            w.width, w.height, w.margin_px, p.n
        ),
        None => format!("{kind}, n = {}", p.n),
    }
}

/// A table cell: 9 characters, always starting with a space so that
/// neighbouring cells never run together.
fn f(v: f64) -> String {
    if v.abs() >= 1e4 || (v != 0.0 && v.abs() < 1e-3) {
        format!(" {v:>8.2e}")
    } else {
        format!(" {v:>8.5}")
    }
}

/// Prints the tables of a profile (Tables 1–4, C5, Φ, M*, w).
pub fn print_profile(p: &AdequacyProfile) -> Result<(), crate::out::StdoutError> {
    let steps: Vec<f64> = p.rows[0].steps.iter().map(|s| s.step).collect();
    for (i, step) in steps.iter().enumerate() {
        let table = match (i, steps.len()) {
            (0, 2) => " (cf. the paper's Table 1, d1)",
            (1, 2) => " (cf. Table 2, d2)",
            _ => "",
        };
        outln!("\nstep h = {step}{table}: criteria, lower is better")?;
        outln!("{:<6}{:>9}{:>9}{:>9}", "method", "C1", "C2", "C3")?;
        for r in &p.rows {
            let c = r.steps[i].criteria;
            outln!("{:<6}{}{}{}", r.member.label(), f(c.c1), f(c.c2), f(c.c3))?;
        }
    }
    if p.rows.iter().all(|r| r.sensitivity.is_some()) {
        outln!(
            "\nsensitivity u_i = C_i(d2)/C_i(d1), d1 = {}, d2 = {} (cf. Table 3); C4 = 1/u_k",
            steps[0],
            steps[steps.len() - 1]
        )?;
        outln!(
            "{:<6}{:>9}{:>9}{:>9}{:>9}{:>9}",
            "method",
            "u_1",
            "u_2",
            "u_3",
            "u_k",
            "C4"
        )?;
        for r in &p.rows {
            if let Some(s) = r.sensitivity {
                outln!(
                    "{:<6}{}{}{}{}{}",
                    r.member.label(),
                    f(s.u1),
                    f(s.u2),
                    f(s.u3),
                    f(s.uk),
                    f(s.c4())
                )?;
            }
        }
        outln!(
            "\nper-criterion weights u_i(m)/Σ_r u_i(r) (the paper's Table 4 rule; higher u, higher weight)"
        )?;
        out!("{:<10}", "criterion")?;
        for r in &p.rows {
            out!("{:>9}", r.member.label())?;
        }
        outln!()?;
        for (i, name) in ["C1", "C2", "C3", "C4 (u_k)"].iter().enumerate() {
            out!("{name:<10}")?;
            for r in &p.rows {
                out!("{}", f(r.sensitivity_weights.map_or(f64::NAN, |w| w[i])))?;
            }
            outln!()?;
        }
    }
    outln!(
        "\nintegral score Φ_k = Σ α_i Ĉ_ik (eq. 3), α = {}, normalisation by {:?}; w_k by eq. (6), ε = {:e}",
        p.alpha,
        p.normalization,
        p.epsilon
    )?;
    outln!(
        "{:<6}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>9}{:>11}",
        "method",
        "C1",
        "C2",
        "C3",
        "C4",
        "C5",
        "Φ_k",
        "w_k",
        "rank",
        "scale s_k"
    )?;
    let ranking = p.ranking();
    for r in &p.rows {
        let c = |i: usize| r.criteria[i].map_or("        –".to_string(), f);
        let rank = ranking.iter().position(|m| *m == r.member).unwrap_or(0) + 1;
        outln!(
            "{:<6}{}{}{}{}{}{}{}{:>9}{:>11.4e}",
            r.member.label(),
            c(0),
            c(1),
            c(2),
            c(3),
            c(4),
            f(r.phi),
            f(r.weight),
            rank,
            r.scale
        )?;
    }
    outln!(
        "(C1–C3 are the mean over the steps; C5 the fraction of perturbed members not identified among decoy places)"
    )?;
    outln!(
        "\nselected method M* = argmin Φ_k (eq. 4): {}",
        p.selected.label()
    )?;
    Ok(())
}

fn plot(dir: &Path, p: &AdequacyProfile) -> anyhow::Result<()> {
    use terranav::io::plot::{LineChart, Series, bar_chart, line_chart};
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let steps: Vec<f64> = p.rows[0].steps.iter().map(|s| s.step).collect();
    for (i, step) in steps.iter().enumerate() {
        let series = p
            .rows
            .iter()
            .map(|r| {
                let d = &r.steps[i].distances;
                let mut points: Vec<(f64, f64)> = d
                    .left
                    .iter()
                    .enumerate()
                    .rev()
                    .map(|(j, v)| (-((j + 1) as f64) * step, v / r.scale))
                    .collect();
                points.push((0.0, d.zero / r.scale));
                points.extend(
                    d.right
                        .iter()
                        .enumerate()
                        .map(|(j, v)| (((j + 1) as f64) * step, v / r.scale)),
                );
                Series {
                    name: r.member.label().to_string(),
                    points,
                }
            })
            .collect();
        let chart = LineChart {
            title: format!("D_k(S_0, S_j), step h = {step}"),
            x_label: "shift j·h".to_string(),
            y_label: "distance / s_k (median family distance)".to_string(),
            series,
        };
        line_chart(&dir.join(format!("distances_step{step}.png")), &chart)?;
    }
    let bars: Vec<(String, f64)> = p
        .rows
        .iter()
        .map(|r| (r.member.label().to_string(), r.phi))
        .collect();
    bar_chart(
        &dir.join("phi.png"),
        &format!("Φ_k, α = {} (lower is better)", p.alpha),
        "Φ_k",
        &bars,
    )?;
    Ok(())
}
