//! `terranav demo`: the main job on the bundled real aerial imagery.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use terranav::adequacy::{self, AdequacyConfig};
use terranav::io::plot::{LineChart, Series};
use terranav::{GrayImage, Method, Methods, Signal};

use crate::config::PipelineConfig;

/// Run the main job on the bundled real aerial imagery and write a report.
///
/// 1. The structural signal S(t) of a real frame (Atlanta, 0.5 m/px) as CSV
///    and a chart (the paper's Fig. 5).
/// 2. D_k between that frame and the same frame shifted by 2, 4, 8 and 16
///    pixels (non-circular: new terrain enters), for the six methods.
/// 3. The adequacy of the six methods (C1–C5, Φ_k, M*, w_k; eq. 3–6) for
///    three landscapes: wooded suburb (Atlanta), suburban grid and desert
///    (Las Vegas), water and fields (San Francisco Bay, Landsat 30 m).
/// 4. Recognition: the shifted frame against the frame and the other
///    landscapes, by each method and by the adaptive metric D_A (eq. 5).
///
/// Everything goes to `--out` (default ./terranav-demo/); a summary is
/// printed.
#[derive(clap::Args)]
pub struct Args {
    /// Folder for the report (created; files in it are replaced).
    #[arg(long, value_name = "DIR", default_value = "terranav-demo")]
    pub out: PathBuf,
    /// Folder with the bundled imagery (default: data/aerial of this
    /// repository).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
}

const ATLANTA: &str = "spacenet_atlanta_pan_0.5m.tif";
const LANDSCAPES: [(&str, &str); 3] = [
    (ATLANTA, "wooded suburb (Atlanta, 0.5 m)"),
    (
        "spacenet_vegas_pan_0.3m.tif",
        "suburban grid and desert (Las Vegas, 0.3 m)",
    ),
    (
        "landsat7_sfbay_30m.tif",
        "water, fields and towns (SF Bay, Landsat 30 m)",
    ),
];
const SHIFTS_PX: [usize; 5] = [0, 2, 4, 8, 16];
const WINDOW_PX: usize = 256;

/// Runs `terranav demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let data = match args.data {
        Some(d) => d,
        None => default_data_dir(),
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let config = PipelineConfig::default();
    let methods = Methods::new(&config.methods)?;
    let mut summary = String::new();
    let read = |name: &str| -> anyhow::Result<GrayImage> {
        let path = data.join(name);
        terranav::io::frame::read_gray(&path)
            .with_context(|| format!("bundled image {} (pass --data DIR)", path.display()))
    };

    // 1. The structural signal of a real frame.
    let atlanta = read(ATLANTA)?;
    let (x0, y0) = (300, 300);
    let frame = window(&atlanta, x0, y0, WINDOW_PX)?;
    let cs = terranav::imagery::structural_image(&frame, &config.signal, None)?;
    let signal = Signal::linearize(&cs, terranav::Linearization::Snake);
    let mut csv = String::from("t,s\n");
    for (t, s) in signal.values().iter().enumerate() {
        writeln!(csv, "{t},{s}")?;
    }
    terranav::io::write_atomic(&args.out.join("signal.csv"), csv.as_bytes())?;
    terranav::io::plot::line_chart(
        &args.out.join("signal.png"),
        &LineChart {
            title: format!(
                "Structural signal S(t), {WINDOW_PX}×{WINDOW_PX} px of {ATLANTA}, N = 32, snake"
            ),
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
        },
    )?;
    writeln!(
        summary,
        "1. Structural signal of a {WINDOW_PX}×{WINDOW_PX} px Atlanta frame: {} samples → signal.csv, signal.png",
        signal.len()
    )?;

    // 2. Distances to shifted copies.
    let prepared = |img: &GrayImage| -> anyhow::Result<Vec<terranav::Features>> {
        let cs = terranav::imagery::structural_image(img, &config.signal, None)?;
        Ok(Method::ALL
            .iter()
            .map(|&m| {
                methods
                    .get(m)
                    .prepare(&Signal::linearize(&cs, *config.signal.linearization.get(m)))
            })
            .collect())
    };
    let shifted: Vec<Vec<terranav::Features>> = SHIFTS_PX
        .iter()
        .map(|&s| prepared(&window(&atlanta, x0 + s, y0, WINDOW_PX)?))
        .collect::<anyhow::Result<_>>()?;
    let mut table = format!(
        "method,{}\n",
        SHIFTS_PX.map(|s| format!("shift_{s}px")).join(",")
    );
    let mut series = Vec::new();
    writeln!(
        summary,
        "\n2. D_k(frame, frame shifted east by s px), smaller is more similar:"
    )?;
    writeln!(
        summary,
        "   {:<5}{}",
        "",
        SHIFTS_PX
            .map(|s| format!("{:>10}", format!("s={s}")))
            .join("")
    )?;
    for (k, &m) in Method::ALL.iter().enumerate() {
        let d: Vec<f64> = shifted
            .iter()
            .map(|f| methods.get(m).distance(&shifted[0][k], &f[k]))
            .collect();
        writeln!(
            table,
            "{},{}",
            m.label(),
            d.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )?;
        writeln!(
            summary,
            "   {:<5}{}",
            m.label(),
            d.iter().map(|v| format!("{v:>10.4}")).collect::<String>()
        )?;
        let d0 = d.iter().cloned().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        series.push(Series {
            name: m.label().into(),
            points: SHIFTS_PX
                .iter()
                .zip(&d)
                .map(|(&s, &v)| (s as f64, v / d0))
                .collect(),
        });
    }
    terranav::io::write_atomic(&args.out.join("shifts.csv"), table.as_bytes())?;
    terranav::io::plot::line_chart(
        &args.out.join("shifts.png"),
        &LineChart {
            title: "Distance to the shifted frame, each method scaled to its maximum".into(),
            x_label: "shift east (px at 0.5 m/px)".into(),
            y_label: "D_k / max D_k".into(),
            series,
        },
    )?;
    writeln!(summary, "   → shifts.csv, shifts.png")?;

    // 3. Adequacy per landscape.
    writeln!(
        summary,
        "\n3. Adequacy of the methods per landscape (Φ_k lower is better; w_k by eq. 6):"
    )?;
    let mut profiles = Vec::new();
    for (name, what) in LANDSCAPES {
        let base = terranav::family::square_base(&read(name)?, super::adequacy::DEFAULT_BASE_PX)?;
        let profile = adequacy::assess(&base, &config.signal, &methods, &AdequacyConfig::default())
            .with_context(|| format!("adequacy of {name}"))?;
        let weights = profile
            .rows
            .iter()
            .map(|r| format!("{} {:.2}", r.method.label(), r.weight))
            .collect::<Vec<_>>()
            .join(", ");
        writeln!(
            summary,
            "   {what}: M* = {}; w: {weights}",
            profile.selected.label()
        )?;
        profiles.push(serde_json::json!({ "image": name, "landscape": what, "profile": profile }));
    }
    let json = serde_json::to_string_pretty(&profiles)?;
    terranav::io::write_atomic(&args.out.join("adequacy.json"), json.as_bytes())?;
    writeln!(
        summary,
        "   → adequacy.json (every criterion, Φ, weights and scales)"
    )?;

    // 4. Recognition of the shifted frame among landscapes.
    let query = &shifted[2]; // shifted by 4 px
    let mut candidates = vec![("Atlanta frame (true place)".to_string(), shifted[0].clone())];
    for (name, what) in &LANDSCAPES[1..] {
        let img = read(name)?;
        let side = WINDOW_PX.min(img.width()).min(img.height());
        let win = window(
            &img,
            (img.width() - side) / 2,
            (img.height() - side) / 2,
            side,
        )?;
        candidates.push((what.to_string(), prepared(&win)?));
    }
    let other = window(&atlanta, 600, 550, WINDOW_PX)?;
    candidates.push((
        "Atlanta, another place 330 m away".into(),
        prepared(&other)?,
    ));
    let base = terranav::family::square_base(&frame, super::adequacy::DEFAULT_BASE_PX)?;
    let ensemble =
        adequacy::assess(&base, &config.signal, &methods, &AdequacyConfig::default())?.ensemble();
    writeln!(
        summary,
        "\n4. The frame shifted by 4 px against candidate places (smallest = recognised):"
    )?;
    let mut correct = Vec::new();
    for (k, &m) in Method::ALL.iter().enumerate() {
        let d: Vec<f64> = candidates
            .iter()
            .map(|c| methods.get(m).distance(&query[k], &c.1[k]))
            .collect();
        correct.push((m.label().to_string(), argmin(&d) == 0, d));
    }
    let da: Vec<f64> = (0..candidates.len())
        .map(|c| {
            let mut per = terranav::method::PerMethod::<Option<f64>>::default();
            for (k, &m) in Method::ALL.iter().enumerate() {
                *per.get_mut(m) = Some(correct[k].2[c]);
            }
            ensemble.distance(&per)
        })
        .collect::<terranav::Result<_>>()?;
    correct.push(("adaptive".into(), argmin(&da) == 0, da));
    for (label, ok, d) in &correct {
        let best = argmin(d);
        writeln!(
            summary,
            "   {label:<9} → {} ({})",
            candidates[best].0,
            if *ok { "right" } else { "WRONG" }
        )?;
    }

    terranav::io::write_atomic(&args.out.join("summary.txt"), summary.as_bytes())?;
    print!("{summary}");
    println!(
        "\nReport written to {}/ (summary.txt, signal.*, shifts.*, adequacy.json)",
        args.out.display()
    );
    Ok(())
}

fn argmin(d: &[f64]) -> usize {
    d.iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

fn window(image: &GrayImage, x0: usize, y0: usize, side: usize) -> anyhow::Result<GrayImage> {
    Ok(terranav::family::crop(image, x0, y0, side, side)?)
}

/// `data/aerial` in the working directory, else in the source tree this
/// binary was built from.
fn default_data_dir() -> PathBuf {
    let local = Path::new("data/aerial");
    if local.is_dir() {
        return local.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/aerial")
}
