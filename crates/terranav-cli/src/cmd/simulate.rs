//! `terranav simulate`: a closed-loop GNSS-denied flight from a scenario
//! file (paper §3.6), one run with its report, or a Monte-Carlo series.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::out::{out, outln};
use anyhow::Context;
use terranav::sim::Mission;
use terranav::sim::report::{Stat, monte_carlo, write_report};

/// Simulate a GNSS-denied flight over a real orthophoto: the camera frames
/// (rendered from the map for the true pose) are recognised against the
/// reference base built from the map along the route, the fixes correct
/// the navigation filter, the position errors Δx, Δy, Δz drive the
/// controller, and the vehicle comes home along T⁻¹. Beside it, in the same
/// run on the same sensor samples, INS-only dead reckoning.
///
/// Writes summary.json, trace.csv, fixes.csv, map.png, error.png,
/// reliability.png and heading.png (the magnetometer bias estimate) to
/// --out (of the first run); with --runs N > 1 also runs.csv (one row per
/// run, with its simulated and estimated magnetometer bias) and
/// montecarlo.json, and prints the median and 95th percentile
/// of each figure.
#[derive(clap::Args)]
pub struct Args {
    /// The scenario file (TOML; paths in it are relative to it).
    #[arg(value_name = "SCENARIO")]
    pub scenario: PathBuf,
    /// Folder for the report (created; files in it are replaced).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Number of runs (default: the scenario's sim.runs, or 1 with --seed).
    #[arg(long, value_name = "N")]
    pub runs: Option<usize>,
    /// Seed of the first run (default: the scenario's sim.seed).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
}

/// Runs `terranav simulate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let mission = Mission::load(&args.scenario)?;
    let built_s = started.elapsed().as_secs_f64();
    let seed = args.seed.unwrap_or(mission.scenario.sim.seed);
    let runs = args.runs.unwrap_or(if args.seed.is_some() {
        1
    } else {
        mission.scenario.sim.runs
    });
    if runs == 0 {
        anyhow::bail!("--runs 0: at least one run is needed");
    }
    let outcome = simulate(&mission, seed, runs, &args.out, true)?;
    out!("{}", outcome.text)?;
    outln!(
        "reference base of {} checkpoints built in {built_s:.1} s; report in {}/ (map.png, error.png, reliability.png, heading.png, summary.json, trace.csv)",
        mission.checkpoints().len(),
        args.out.display()
    )?;
    Ok(())
}

/// What [`simulate`] did.
pub struct Outcome {
    /// Printable summary (the first run; with several, the Monte-Carlo
    /// table; the speed against real time).
    pub text: String,
}

/// Runs `runs` seeds from `seed`, writes the report of the first into
/// `out` (and the Monte-Carlo files when `runs` > 1).
pub fn simulate(
    mission: &Mission,
    seed: u64,
    runs: usize,
    out: &Path,
    progress: bool,
) -> anyhow::Result<Outcome> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let bar = if progress {
        indicatif::ProgressBar::new(runs as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} runs ({eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_message("simulating");
    let mut first = None;
    let mut summaries = Vec::with_capacity(runs);
    let mut sim_s = 0.0;
    let mut wall_s = 0.0;
    for k in 0..runs {
        let t0 = Instant::now();
        let run = mission
            .run(seed + k as u64)
            .with_context(|| format!("run with seed {}", seed + k as u64))?;
        wall_s += t0.elapsed().as_secs_f64();
        sim_s += run.summary.duration_s;
        summaries.push(run.summary.clone());
        if first.is_none() {
            first = Some(run);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    let Some(first) = first else {
        anyhow::bail!("no run");
    };
    write_report(out, mission, &first)?;
    let stats = monte_carlo(&summaries);
    let mut text = String::new();
    let s = &first.summary;
    let _ = writeln!(
        text,
        "seed {}: {} in {:.0} s, {:.0} m flown, {:.0} s without GNSS; fixes {} applied / {} rejected / {} wrong of {} frames",
        s.seed,
        if s.completed { "landed" } else { "NOT landed" },
        s.duration_s,
        s.distance_flown_m,
        s.gnss_loss_s,
        s.fixes_accepted,
        s.fixes_rejected,
        s.fixes_wrong,
        s.frames
    );
    let _ = writeln!(
        text,
        "  terrain-aided: RMSE {:.2} m, max {:.2} m, final distance to home {:.2} m",
        s.tan.rmse_m, s.tan.max_error_m, s.tan.final_distance_to_home_m
    );
    let _ = writeln!(
        text,
        "  INS only:      RMSE {:.1} m, max {:.1} m, final distance to home {:.1} m",
        s.ins.rmse_m, s.ins.max_error_m, s.ins.final_distance_to_home_m
    );
    if runs > 1 {
        let _ = writeln!(
            text,
            "\n{runs} runs (seeds {seed}..{}), {} landed:",
            seed + runs as u64 - 1,
            summaries.iter().filter(|s| s.completed).count()
        );
        let _ = writeln!(text, "{}", table(&stats));
        let mut csv = String::from(
            "seed,completed,duration_s,distance_flown_m,gnss_loss_s,tan_rmse_m,tan_max_error_m,tan_final_distance_to_home_m,ins_rmse_m,ins_max_error_m,ins_final_distance_to_home_m,frames,frames_off_map,frames_without_fix,fixes_accepted,fixes_rejected,fixes_wrong,heading_fixes_applied,mag_bias_deg,mag_bias_estimate_deg,mag_bias_sigma_deg\n",
        );
        for s in &summaries {
            let _ = writeln!(
                csv,
                "{},{},{:.2},{:.1},{:.2},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{},{},{},{},{},{},{},{:.4},{:.4},{:.4}",
                s.seed,
                u8::from(s.completed),
                s.duration_s,
                s.distance_flown_m,
                s.gnss_loss_s,
                s.tan.rmse_m,
                s.tan.max_error_m,
                s.tan.final_distance_to_home_m,
                s.ins.rmse_m,
                s.ins.max_error_m,
                s.ins.final_distance_to_home_m,
                s.frames,
                s.frames_off_map,
                s.frames_without_fix,
                s.fixes_accepted,
                s.fixes_rejected,
                s.fixes_wrong,
                s.heading_fixes_applied,
                s.mag_bias_deg,
                s.mag_bias_estimate_deg,
                s.mag_bias_sigma_deg
            );
        }
        terranav::io::write_atomic(&out.join("runs.csv"), csv.as_bytes())?;
        let json = serde_json::to_string_pretty(&stats)?;
        terranav::io::write_atomic(&out.join("montecarlo.json"), json.as_bytes())?;
    }
    let _ = writeln!(
        text,
        "simulated {:.0} s in {:.1} s of computation (single thread): {:.0}× real time",
        sim_s,
        wall_s,
        sim_s / wall_s.max(1e-9)
    );
    Ok(Outcome { text })
}

/// The Monte-Carlo table as Markdown.
pub fn table(stats: &[Stat]) -> String {
    let mut t = String::from("| figure | median | 95th percentile | max |\n|---|---|---|---|\n");
    for s in stats {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} |",
            s.name,
            fmt(s.median),
            fmt(s.p95),
            fmt(s.max)
        );
    }
    t
}

fn fmt(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}
