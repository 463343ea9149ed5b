//! The report of a run: `summary.json`, `trace.csv`, `fixes.csv` and PNG
//! plots (the map with the route, checkpoints and the true, estimated and
//! INS-only trajectories; the position error against time for both; the
//! reliability κ of each fix against time; the magnetometer bias estimate
//! against time with its truth), all written atomically; and the
//! Monte-Carlo table (median and 95th percentile of each figure).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Mission, Run};
use crate::error::{Error, Result};
use crate::io::plot::{LineChart, MapLayer, Series, line_chart, trajectory_map};
use crate::io::write_atomic;
use crate::nav::Phase;

/// Error figures of one estimator in one run (horizontal, metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Figures {
    /// RMSE of the position estimate after the GNSS loss.
    pub rmse_m: f64,
    /// Largest error after the GNSS loss.
    pub max_error_m: f64,
    /// Terrain-aided: true distance of the landed vehicle from home;
    /// INS-only: the error of its estimate at landing.
    pub final_distance_to_home_m: f64,
}

/// The figures of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Seed.
    pub seed: u64,
    /// The vehicle landed before `flight.max_time_s`.
    pub completed: bool,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Horizontal distance flown, m.
    pub distance_flown_m: f64,
    /// Time flown without GNSS, s.
    pub gnss_loss_s: f64,
    /// Terrain-aided navigation.
    pub tan: Figures,
    /// INS-only dead reckoning (same run, same sensor samples).
    pub ins: Figures,
    /// Camera frames processed.
    pub frames: usize,
    /// Frames over the map edge (reported, not rendered).
    pub frames_off_map: usize,
    /// Frames without a fix (no contrast, working area outside the frame).
    pub frames_without_fix: usize,
    /// Fixes applied to the filter.
    pub fixes_accepted: usize,
    /// Fixes not applied (κ below the threshold or χ²-gated).
    pub fixes_rejected: usize,
    /// Applied fixes farther than `navigation.wrong_fix_m` from the truth.
    pub fixes_wrong: usize,
    /// Heading observations of applied fixes applied to the heading filter
    /// (passed its χ² gate).
    #[serde(default)]
    pub heading_fixes_applied: usize,
    /// The magnetometer's simulated bias, degrees.
    #[serde(default)]
    pub mag_bias_deg: f64,
    /// The terrain-aided estimator's estimate of it at the end, degrees.
    #[serde(default)]
    pub mag_bias_estimate_deg: f64,
    /// 1σ of that estimate, degrees.
    #[serde(default)]
    pub mag_bias_sigma_deg: f64,
}

/// One processed camera frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FixRecord {
    /// Time, s.
    pub t_s: f64,
    /// Phase.
    pub phase: Phase,
    /// Recognised checkpoint P* (sequence number), if any.
    pub seq: Option<usize>,
    /// Fix, local m.
    pub x_m: f64,
    /// Fix, local m.
    pub y_m: f64,
    /// True position, local m.
    pub true_x_m: f64,
    /// True position, local m.
    pub true_y_m: f64,
    /// Reliability κ.
    pub reliability: f64,
    /// κ ≥ the threshold.
    pub accepted: bool,
    /// Applied to the filter (accepted and passed the χ² gate).
    pub applied: bool,
    /// Normalised innovation squared of the update.
    pub nis: f64,
    /// Distance of the fix from the truth, m.
    pub error_m: f64,
    /// Applied and farther than `navigation.wrong_fix_m` from the truth.
    pub wrong: bool,
    /// Why there is no fix.
    pub note: String,
    /// σ of the heading the pose search covered (±3σ), degrees.
    pub search_heading_sigma_deg: f64,
    /// σ of the altitude the pose search covered (±3σ), relative.
    pub search_altitude_sigma: f64,
    /// Heading correction of the fix, degrees (true heading = the query's
    /// heading + this).
    pub heading_correction_deg: f64,
    /// Its σ, degrees (NaN when the heading was not searched).
    pub heading_sigma_deg: f64,
    /// What the heading correction should be: true heading − the query's
    /// heading, degrees.
    pub true_heading_correction_deg: f64,
    /// The heading observation was applied to the heading filter.
    pub heading_applied: bool,
    /// Scale correction of the fix (true altitude = the query's × this).
    pub scale_correction: f64,
    /// What it should be: true altitude / the query's altitude.
    pub true_scale_correction: f64,
}

/// One trace sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Time, s.
    pub t_s: f64,
    /// Phase.
    pub phase: Phase,
    /// GNSS available.
    pub gnss: bool,
    /// True position, m.
    pub true_m: [f64; 3],
    /// Terrain-aided estimate, m.
    pub est_m: [f64; 3],
    /// INS-only estimate, m.
    pub ins_m: [f64; 3],
    /// Horizontal error of the estimate, m.
    pub error_m: f64,
    /// Horizontal error of the INS-only estimate, m.
    pub ins_error_m: f64,
    /// Horizontal 1σ of the estimate, m.
    pub sigma_m: f64,
    /// True heading, degrees.
    pub heading_deg: f64,
    /// Estimated heading, degrees.
    pub est_heading_deg: f64,
    /// 1σ of the estimated heading, degrees.
    pub heading_sigma_deg: f64,
    /// Estimated magnetometer bias, degrees.
    pub mag_bias_deg: f64,
    /// 1σ of the estimated magnetometer bias, degrees.
    pub mag_bias_sigma_deg: f64,
    /// The simulated magnetometer bias, degrees.
    pub true_mag_bias_deg: f64,
    /// Estimated gyro yaw-rate bias, deg/s.
    pub gyro_bias_deg_s: f64,
    /// The simulated gyro yaw-rate bias, deg/s.
    pub true_gyro_bias_deg_s: f64,
}

/// The trace as CSV text.
pub fn trace_csv(trace: &[TraceRow]) -> String {
    let mut s = String::from(
        "t_s,phase,gnss,x_m,y_m,z_m,est_x_m,est_y_m,est_z_m,ins_x_m,ins_y_m,ins_z_m,error_m,ins_error_m,sigma_m,heading_deg,est_heading_deg,heading_sigma_deg,mag_bias_deg,mag_bias_sigma_deg,true_mag_bias_deg,gyro_bias_deg_s,true_gyro_bias_deg_s\n",
    );
    for r in trace {
        let _ = writeln!(
            s,
            "{:.2},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.2},{:.2},{:.3},{:.3},{:.3},{:.3},{:.5},{:.5}",
            r.t_s,
            r.phase.name(),
            u8::from(r.gnss),
            r.true_m[0],
            r.true_m[1],
            r.true_m[2],
            r.est_m[0],
            r.est_m[1],
            r.est_m[2],
            r.ins_m[0],
            r.ins_m[1],
            r.ins_m[2],
            r.error_m,
            r.ins_error_m,
            r.sigma_m,
            r.heading_deg,
            r.est_heading_deg,
            r.heading_sigma_deg,
            r.mag_bias_deg,
            r.mag_bias_sigma_deg,
            r.true_mag_bias_deg,
            r.gyro_bias_deg_s,
            r.true_gyro_bias_deg_s
        );
    }
    s
}

/// The processed frames as CSV text.
pub fn fixes_csv(fixes: &[FixRecord]) -> String {
    let mut s = String::from(
        "t_s,phase,seq,x_m,y_m,true_x_m,true_y_m,reliability,accepted,applied,nis,error_m,wrong,note,search_heading_sigma_deg,search_altitude_sigma,heading_correction_deg,heading_sigma_deg,true_heading_correction_deg,heading_applied,scale_correction,true_scale_correction\n",
    );
    for f in fixes {
        let _ = writeln!(
            s,
            "{:.2},{},{},{:.3},{:.3},{:.3},{:.3},{:.4},{},{},{:.3},{:.3},{},\"{}\",{:.3},{:.4},{:.3},{:.3},{:.3},{},{:.5},{:.5}",
            f.t_s,
            f.phase.name(),
            f.seq.map_or(String::new(), |q| q.to_string()),
            f.x_m,
            f.y_m,
            f.true_x_m,
            f.true_y_m,
            f.reliability,
            u8::from(f.accepted),
            u8::from(f.applied),
            f.nis,
            f.error_m,
            u8::from(f.wrong),
            f.note.replace('"', "'"),
            f.search_heading_sigma_deg,
            f.search_altitude_sigma,
            f.heading_correction_deg,
            f.heading_sigma_deg,
            f.true_heading_correction_deg,
            u8::from(f.heading_applied),
            f.scale_correction,
            f.true_scale_correction
        );
    }
    s
}

/// Writes the report of `run` into `dir` (created if missing):
/// `summary.json`, `trace.csv`, `fixes.csv`, `map.png`, `error.png`,
/// `reliability.png`, `heading.png`.
///
/// # Errors
/// [`Error::Io`] for the folder or a file; [`Error::Plot`] when a plot
/// cannot be drawn.
pub fn write_report(dir: &Path, mission: &Mission, run: &Run) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let json = serde_json::to_string_pretty(&run.summary).map_err(|e| Error::Io {
        path: dir.join("summary.json"),
        source: std::io::Error::other(e),
    })?;
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    write_atomic(&dir.join("trace.csv"), trace_csv(&run.trace).as_bytes())?;
    write_atomic(&dir.join("fixes.csv"), fixes_csv(&run.fixes).as_bytes())?;
    plot_map(&dir.join("map.png"), mission, run)?;
    plot_error(&dir.join("error.png"), run)?;
    plot_reliability(&dir.join("reliability.png"), run)?;
    plot_heading_bias(&dir.join("heading.png"), run)?;
    Ok(())
}

/// The map with the route, the checkpoints and the three trajectories.
///
/// # Errors
/// As [`trajectory_map`].
pub fn plot_map(path: &Path, mission: &Mission, run: &Run) -> Result<()> {
    let xy = |p: [f64; 3]| (p[0], p[1]);
    let route: Vec<(f64, f64)> = mission
        .route()
        .waypoints()
        .iter()
        .map(|w| (w.x_m, w.y_m))
        .collect();
    let checkpoints: Vec<(f64, f64)> = mission
        .checkpoints()
        .iter()
        .map(|c| (c.x_m, c.y_m))
        .collect();
    let fixes: Vec<(f64, f64)> = run
        .fixes
        .iter()
        .filter(|f| f.applied)
        .map(|f| (f.x_m, f.y_m))
        .collect();
    let layers = vec![
        MapLayer::line("route T", route, (255, 255, 255), 3),
        MapLayer::points("checkpoints", checkpoints, (255, 215, 0), 4),
        MapLayer::line(
            "INS only",
            run.trace.iter().map(|r| xy(r.ins_m)).collect(),
            (214, 39, 40),
            2,
        ),
        MapLayer::line(
            "true",
            run.trace.iter().map(|r| xy(r.true_m)).collect(),
            (44, 160, 44),
            2,
        ),
        MapLayer::line(
            "estimate",
            run.trace.iter().map(|r| xy(r.est_m)).collect(),
            (31, 119, 180),
            1,
        ),
        MapLayer::points("applied fixes", fixes, (148, 103, 189), 2),
    ];
    let s = &run.summary;
    let title = format!(
        "seed {}: RMSE {:.2} m, home {:.2} m (INS only {:.0} m / {:.0} m)",
        s.seed,
        s.tan.rmse_m,
        s.tan.final_distance_to_home_m,
        s.ins.rmse_m,
        s.ins.final_distance_to_home_m
    );
    trajectory_map(path, mission.map(), &title, &layers)
}

/// Position error against time, terrain-aided and INS-only (log scale).
///
/// # Errors
/// As [`line_chart`].
pub fn plot_error(path: &Path, run: &Run) -> Result<()> {
    let lg = |v: f64| v.max(1e-3).log10();
    line_chart(
        path,
        &LineChart {
            title: "Horizontal position error".into(),
            x_label: "time, s".into(),
            y_label: "log10(error, m)".into(),
            series: vec![
                Series {
                    name: "terrain-aided".into(),
                    points: run.trace.iter().map(|r| (r.t_s, lg(r.error_m))).collect(),
                },
                Series {
                    name: "INS only".into(),
                    points: run
                        .trace
                        .iter()
                        .map(|r| (r.t_s, lg(r.ins_error_m)))
                        .collect(),
                },
                Series {
                    name: "terrain-aided 3σ".into(),
                    points: run
                        .trace
                        .iter()
                        .map(|r| (r.t_s, lg(3.0 * r.sigma_m)))
                        .collect(),
                },
            ],
        },
    )
}

/// Reliability κ of each fix against time (applied and not applied).
///
/// # Errors
/// As [`crate::io::plot::scatter_chart`].
pub fn plot_reliability(path: &Path, run: &Run) -> Result<()> {
    let pts = |applied: bool| -> Vec<(f64, f64)> {
        run.fixes
            .iter()
            .filter(|f| f.reliability.is_finite() && f.applied == applied)
            .map(|f| (f.t_s, f.reliability))
            .collect()
    };
    crate::io::plot::scatter_chart(
        path,
        "Reliability κ of each fix",
        "time, s",
        "κ",
        &[
            ("applied".to_string(), pts(true)),
            ("rejected".to_string(), pts(false)),
        ],
    )
}

/// The terrain-aided estimator's magnetometer bias b̂_m ± 2σ against time,
/// with the simulated bias.
///
/// # Errors
/// As [`line_chart`].
pub fn plot_heading_bias(path: &Path, run: &Run) -> Result<()> {
    let series = |name: &str, f: &dyn Fn(&TraceRow) -> f64| Series {
        name: name.into(),
        points: run.trace.iter().map(|r| (r.t_s, f(r))).collect(),
    };
    let s = &run.summary;
    line_chart(
        path,
        &LineChart {
            title: format!(
                "Magnetometer bias: simulated {:.2}°, estimated {:.2}° ± {:.2}° at the end",
                s.mag_bias_deg, s.mag_bias_estimate_deg, s.mag_bias_sigma_deg
            ),
            x_label: "time, s".into(),
            y_label: "bias, degrees".into(),
            series: vec![
                series("estimate", &|r| r.mag_bias_deg),
                series("estimate + 2σ", &|r| {
                    r.mag_bias_deg + 2.0 * r.mag_bias_sigma_deg
                }),
                series("estimate − 2σ", &|r| {
                    r.mag_bias_deg - 2.0 * r.mag_bias_sigma_deg
                }),
                series("simulated", &|r| r.true_mag_bias_deg),
            ],
        },
    )
}

/// One row of the Monte-Carlo table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    /// Figure name.
    pub name: String,
    /// Median over the runs.
    pub median: f64,
    /// 95th percentile over the runs (linear interpolation).
    pub p95: f64,
    /// Largest value.
    pub max: f64,
}

/// Percentile `q` ∈ [0, 1] of `v` (linear interpolation between order
/// statistics); NaN for no values.
pub fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    s[lo] + (pos - lo as f64) * (s[hi] - s[lo])
}

/// Median, 95th percentile and maximum of each figure over `runs`.
pub fn monte_carlo(runs: &[Summary]) -> Vec<Stat> {
    type Figure = (&'static str, fn(&Summary) -> f64);
    let figures: [Figure; 14] = [
        ("TAN RMSE (m)", |s| s.tan.rmse_m),
        ("TAN max error (m)", |s| s.tan.max_error_m),
        ("TAN final distance to home (m)", |s| {
            s.tan.final_distance_to_home_m
        }),
        ("INS-only RMSE (m)", |s| s.ins.rmse_m),
        ("INS-only max error (m)", |s| s.ins.max_error_m),
        ("INS-only final distance to home (m)", |s| {
            s.ins.final_distance_to_home_m
        }),
        ("fixes accepted", |s| s.fixes_accepted as f64),
        ("fixes rejected", |s| s.fixes_rejected as f64),
        ("fixes wrong", |s| s.fixes_wrong as f64),
        ("heading fixes applied", |s| s.heading_fixes_applied as f64),
        ("magnetometer bias error at landing (deg)", |s| {
            (s.mag_bias_estimate_deg - s.mag_bias_deg).abs()
        }),
        ("magnetometer bias σ at landing (deg)", |s| {
            s.mag_bias_sigma_deg
        }),
        ("time without GNSS (s)", |s| s.gnss_loss_s),
        ("distance flown (m)", |s| s.distance_flown_m),
    ];
    figures
        .iter()
        .map(|(name, f)| {
            let v: Vec<f64> = runs.iter().map(f).collect();
            Stat {
                name: (*name).to_string(),
                median: percentile(&v, 0.5),
                p95: percentile(&v, 0.95),
                max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_interpolates_between_order_statistics() {
        let v = [4.0, 1.0, 3.0, 2.0, 5.0];
        assert_eq!(percentile(&v, 0.5), 3.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert_eq!(percentile(&v, 1.0), 5.0);
        assert!((percentile(&v, 0.95) - 4.8).abs() < 1e-12);
        assert!(percentile(&[], 0.5).is_nan());
    }
}
