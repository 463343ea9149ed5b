//! `terranav demo`: the project's main job — a closed-loop GNSS-denied
//! flight over the bundled real orthophoto (paper §3.6).

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::out::{out, outln};
use anyhow::Context;
use terranav::sim::Mission;

/// Fly the bundled scenario: a multicopter over the SpaceNet Atlanta
/// orthophoto (0.5 m/px) loses GNSS right after take-off, flies a 1.8 km
/// lawnmower route at 50 m on its camera (frames rendered from the map for
/// the true pose, recognised against the reference base built on the fly
/// from the map along the route), comes home along the reversed route T⁻¹
/// and lands. Beside it, on the same sensor samples, INS-only dead
/// reckoning.
///
/// Writes the report to --out (default ./terranav-demo/): summary.json,
/// trace.csv, fixes.csv, map.png (route, checkpoints, true / estimated /
/// INS-only trajectories), error.png, reliability.png; prints a summary.
#[derive(clap::Args)]
pub struct Args {
    /// Folder for the report (created; files in it are replaced).
    #[arg(long, value_name = "DIR", default_value = "terranav-demo")]
    pub out: PathBuf,
    /// The scenario (default: data/scenarios/atlanta.toml of this
    /// repository).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Seed of the run.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Number of runs (seeds seed, seed + 1, …); > 1 adds the Monte-Carlo
    /// table.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub runs: usize,
}

/// Runs `terranav demo`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let scenario = args.scenario.unwrap_or_else(default_scenario);
    if args.runs == 0 {
        anyhow::bail!("--runs 0: at least one run is needed");
    }
    let mission = Mission::load(&scenario).with_context(|| {
        format!(
            "bundled scenario {} (pass --scenario FILE)",
            scenario.display()
        )
    })?;
    outln!(
        "terranav demo: {} over {} — {:.0} m route, {} checkpoints, GNSS lost at {} s, return along T⁻¹",
        scenario.display(),
        mission.map().path().display(),
        mission.route().length_m(),
        mission.checkpoints().len(),
        mission
            .scenario
            .gnss
            .loss_time_s
            .map_or("(never)".to_string(), |t| format!("{t}")),
    )?;
    let outcome = super::simulate::simulate(&mission, args.seed, args.runs, &args.out, true)?;
    out!("{}", outcome.text)?;
    outln!(
        "plots: {0}/map.png (trajectories), {0}/error.png, {0}/reliability.png; data: {0}/summary.json, {0}/trace.csv, {0}/fixes.csv ({1:.1} s in all)",
        args.out.display(),
        started.elapsed().as_secs_f64()
    )?;
    Ok(())
}

fn default_scenario() -> PathBuf {
    let local = Path::new("data/scenarios/atlanta.toml");
    if local.is_file() {
        return local.to_path_buf();
    }
    let bundled = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenarios/atlanta.toml");
    bundled.canonicalize().unwrap_or(bundled)
}
