//! The closed loop of §3.6 in simulation over the bundled Atlanta
//! orthophoto: zero noise follows the route, GNSS throughout keeps the
//! estimate within GNSS accuracy, the estimator is consistent in the loop,
//! terrain-aided flight comes home, a magnetometer bias is learned from the
//! fixes' heading corrections, and water seen by the camera is rejected
//! (dead reckoning instead of a jump). The renderer's tilt agrees with the
//! geometric correction of §3.2 (an independent implementation).

use std::path::{Path, PathBuf};

use terranav::imagery::{ViewGeometry, structural_image};
use terranav::io::map::Map;
use terranav::io::route::{Route, Waypoint};
use terranav::nav::Phase;
use terranav::nav::guidance::distance_to_polyline;
use terranav::sim::camera::{CameraModel, Pose, render_geometry};
use terranav::sim::{Mission, Scenario};
use terranav::{GrayImage, SignalConfig};

fn atlanta_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/aerial/spacenet_atlanta_pan_0.5m.tif")
}

fn atlanta() -> Map {
    Map::open(&atlanta_path(), None).unwrap()
}

/// An out-and-back route along the southern band of the map: 330 m east,
/// 45 m north, 200 m west.
fn route() -> Route {
    let w = |x_m, y_m| Waypoint {
        x_m,
        y_m,
        z_m: 50.0,
    };
    Route::new(vec![
        w(-165.0, -170.0),
        w(165.0, -170.0),
        w(165.0, -125.0),
        w(-35.0, -125.0),
    ])
    .unwrap()
}

fn scenario(extra: &str) -> Scenario {
    let text = format!("[map]\npath = \"m.tif\"\n[route]\npath = \"r.csv\"\n{extra}");
    Scenario::parse(&text, Path::new("test.toml")).unwrap()
}

const QUIET: &str = "[imu]\ngrade = \"perfect\"\n[wind]\nmean_m_s = [0.0, 0.0]\ngust_sigma_m_s = 0.0\n\
[baro]\nsigma_m = 0.0\ndrift_m_rts = 0.0\n[magnetometer]\nsigma_deg = 0.0\nbias_sigma_deg = 0.0\n\
[gnss]\nsigma_h_m = 0.0\nsigma_v_m = 0.0\nloss_time_s = 5.0\n";

#[test]
fn zero_noise_follows_the_route_and_lands_home() {
    let s = scenario(&format!("{QUIET}[camera]\nenabled = false\n"));
    let mission = Mission::new(s, atlanta(), route()).unwrap();
    let run = mission.run(1).unwrap();
    assert!(run.summary.completed);
    let pts: Vec<[f64; 3]> = mission
        .route()
        .waypoints()
        .iter()
        .map(|w| [w.x_m, w.y_m, w.z_m])
        .collect();
    let cross: Vec<f64> = run
        .trace
        .iter()
        .filter(|r| matches!(r.phase, Phase::Outbound | Phase::Return))
        .map(|r| distance_to_polyline(r.true_m, &pts))
        .collect();
    let rms = (cross.iter().map(|d| d * d).sum::<f64>() / cross.len() as f64).sqrt();
    let max = cross.iter().copied().fold(0.0, f64::max);
    eprintln!("cross-track RMS {rms:.3} m, max {max:.3} m");
    // Only the turns at the waypoints leave the legs (by less than the
    // acceptance radius plus the braking overshoot).
    assert!(rms < 0.3, "cross-track RMS {rms}");
    assert!(max < 1.5, "cross-track max {max}");
    // With no noise the estimate is the truth.
    assert!(run.summary.tan.max_error_m < 1e-6, "{:?}", run.summary.tan);
    assert!(
        run.summary.tan.final_distance_to_home_m < 0.5,
        "{:?}",
        run.summary.tan
    );
    // Outbound along T and back along T⁻¹ flies the route twice.
    let d = 2.0 * mission.route().length_m();
    assert!(
        (run.summary.distance_flown_m - d).abs() < 0.05 * d,
        "{}",
        run.summary.distance_flown_m
    );
}

#[test]
fn with_gnss_throughout_the_estimate_stays_within_gnss_accuracy() {
    let s = scenario("[camera]\nenabled = false\n[gnss]\nsigma_h_m = 1.5\n");
    let mut s = s;
    s.gnss.loss_time_s = None;
    let mission = Mission::new(s, atlanta(), route()).unwrap();
    for seed in 1..=3 {
        let run = mission.run(seed).unwrap();
        let errs: Vec<f64> = run.trace.iter().map(|r| r.error_m).collect();
        let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
        // The horizontal GNSS error has RMS √2·1.5 ≈ 2.1 m; filtered it is less.
        assert!(rms < 1.5 * 2f64.sqrt(), "seed {seed}: RMS {rms}");
        let within = errs
            .iter()
            .filter(|&&e| e <= 3.0 * 1.5 * 2f64.sqrt())
            .count();
        assert!(within as f64 >= 0.99 * errs.len() as f64, "seed {seed}");
        assert!(run.trace.iter().all(|r| r.gnss));
    }
}

#[test]
fn terrain_aided_flight_comes_home_and_its_error_stays_within_three_sigma() {
    let mission = Mission::new(scenario(""), atlanta(), route()).unwrap();
    let (mut inside, mut total) = (0usize, 0usize);
    for seed in 1..=2 {
        let run = mission.run(seed).unwrap();
        let s = &run.summary;
        assert!(s.completed, "seed {seed}");
        assert_eq!(s.fixes_wrong, 0, "seed {seed}");
        assert!(s.fixes_accepted > 50, "seed {seed}: {s:?}");
        assert!(s.tan.rmse_m < 3.0, "seed {seed}: {s:?}");
        assert!(s.tan.final_distance_to_home_m < 5.0, "seed {seed}: {s:?}");
        // Dead reckoning alone drifts far more over the same samples.
        assert!(s.ins.rmse_m > 5.0 * s.tan.rmse_m, "seed {seed}: {s:?}");
        for r in run.trace.iter().filter(|r| !r.gnss) {
            total += 1;
            if r.error_m <= 3.0 * r.sigma_m {
                inside += 1;
            }
        }
    }
    let share = inside as f64 / total as f64;
    assert!(share >= 0.95, "within 3σ in {share} of the steps");
}

/// The issue-11 condition on the short route: a magnetometer bias drawn
/// with σ 5°. The fixes' heading corrections (pose search with σ from the
/// estimator) teach the heading filter the bias; with the pose search off
/// (`[recognition]` σ = 0) nothing measures the heading and the bias stays
/// at its prior.
#[test]
fn a_magnetometer_bias_is_learned_from_the_fixes_heading_corrections() {
    let biased = "[magnetometer]\nbias_sigma_deg = 5.0\n";
    let mission = Mission::new(scenario(biased), atlanta(), route()).unwrap();
    for seed in 1..=2 {
        let s = mission.run(seed).unwrap().summary;
        assert!(s.completed, "seed {seed}");
        assert_eq!(s.fixes_wrong, 0, "seed {seed}: {s:?}");
        assert!(s.heading_fixes_applied > 20, "seed {seed}: {s:?}");
        assert!(s.mag_bias_sigma_deg < 0.5, "seed {seed}: {s:?}");
        let err = (s.mag_bias_estimate_deg - s.mag_bias_deg).abs();
        assert!(err <= 3.0 * s.mag_bias_sigma_deg, "seed {seed}: {s:?}");
        assert!(s.tan.rmse_m < 3.0, "seed {seed}: {s:?}");
    }
    let off = format!("{biased}[recognition]\nheading_sigma_deg = 0\naltitude_sigma = 0\n");
    let mission = Mission::new(scenario(&off), atlanta(), route()).unwrap();
    let s = mission.run(1).unwrap().summary;
    assert_eq!(s.heading_fixes_applied, 0, "{s:?}");
    assert!(s.mag_bias_sigma_deg > 4.0, "{s:?}");
}

#[test]
fn water_seen_by_the_camera_is_rejected_and_dead_reckoning_takes_over() {
    let map = atlanta();
    let base_map =
        Map::from_image("atlanta", map.to_image().unwrap(), None, map.gsd_x_m()).unwrap();
    // Water: a band x ∈ [-40, 60] m across the whole map, one grey level
    // (the camera adds its noise and drift).
    let (w, h) = (map.width(), map.height());
    let mut px = map.to_image().unwrap().pixels().to_vec();
    for row in 0..h {
        for col in 0..w {
            let (x, _) = base_map.local_from_pixel(col as f64, row as f64);
            if (-40.0..=60.0).contains(&x) {
                px[row * w + col] = 0.25;
            }
        }
    }
    let water = Map::from_image(
        "water",
        GrayImage::new(w, h, px).unwrap(),
        None,
        map.gsd_x_m(),
    )
    .unwrap();
    let mission = Mission::new(scenario(""), base_map, route())
        .unwrap()
        .with_camera_map(water);
    let half_footprint = 30.0;
    for seed in 1..=2 {
        let run = mission.run(seed).unwrap();
        let over_water = |x: f64| (-40.0 + half_footprint..=60.0 - half_footprint).contains(&x);
        let frames: Vec<_> = run
            .fixes
            .iter()
            .filter(|f| over_water(f.true_x_m))
            .collect();
        assert!(!frames.is_empty(), "seed {seed}: no frame over water");
        for f in &frames {
            assert!(!f.applied, "seed {seed}: fix over water applied: {f:?}");
        }
        // Reliability is low: most water frames fall below the threshold
        // κ = 0.1 (the few above it are refused by the χ² gate, above).
        let kappa: Vec<f64> = frames
            .iter()
            .map(|f| if f.seq.is_some() { f.reliability } else { 0.0 })
            .collect();
        let above = kappa.iter().filter(|&&k| k >= 0.1).count();
        assert!(
            above * 5 <= kappa.len(),
            "seed {seed}: {above} of {} water frames with κ ≥ 0.1: {kappa:?}",
            kappa.len()
        );
        let mut sorted = kappa.clone();
        sorted.sort_by(f64::total_cmp);
        assert!(sorted[sorted.len() / 2] < 0.1, "seed {seed}: {kappa:?}");
        assert_eq!(run.summary.fixes_wrong, 0);
        // No jump: over the water the estimate moves as the truth does.
        for pair in run.trace.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            if !(over_water(a.true_m[0]) && over_water(b.true_m[0])) {
                continue;
            }
            let de = (b.est_m[0] - a.est_m[0], b.est_m[1] - a.est_m[1]);
            let dt = (b.true_m[0] - a.true_m[0], b.true_m[1] - a.true_m[1]);
            let jump = (de.0 - dt.0).hypot(de.1 - dt.1);
            assert!(jump < 0.2, "seed {seed}: jump {jump} m at t = {}", b.t_s);
        }
        assert!(run.summary.completed);
        assert!(
            run.summary.tan.final_distance_to_home_m < 5.0,
            "{:?}",
            run.summary
        );
    }
}

#[test]
fn a_tilted_render_is_undone_by_the_geometric_correction() {
    let map = atlanta();
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 128,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    let mut config = SignalConfig {
        gsd_m: Some(0.5),
        size: 32,
        ..SignalConfig::default()
    };
    config.working_area.fraction = 0.6;
    let cs = |heading: f64, roll: f64, pitch: f64| {
        let pose = Pose {
            position_m: [20.0, -60.0, 50.0],
            heading_deg: heading,
            roll_deg: roll,
            pitch_deg: pitch,
        };
        let frame = render_geometry(&map, &model, &pose).unwrap();
        let view = ViewGeometry {
            heading_deg: heading,
            altitude_m: 50.0,
            hfov_deg: 60.0,
            roll_deg: roll,
            pitch_deg: pitch,
        };
        structural_image(&frame, &config, Some(&view)).unwrap()
    };
    let level = cs(0.0, 0.0, 0.0);
    let corr = |a: &GrayImage, b: &GrayImage| {
        let n = a.pixels().len() as f64;
        a.pixels()
            .iter()
            .zip(b.pixels())
            .map(|(&x, &y)| f64::from(x) * f64::from(y))
            .sum::<f64>()
            / n
    };
    for (h, r, p) in [
        (30.0, 0.0, 0.0),
        (0.0, 8.0, 0.0),
        (0.0, 0.0, -8.0),
        (120.0, 5.0, 6.0),
    ] {
        let c = corr(&level, &cs(h, r, p));
        assert!(c > 0.9, "heading {h} roll {r} pitch {p}: ρ = {c}");
    }
    // A wrong pitch sign is detected (the test can fail).
    let pose = Pose {
        position_m: [20.0, -60.0, 50.0],
        heading_deg: 0.0,
        roll_deg: 0.0,
        pitch_deg: 10.0,
    };
    let frame = render_geometry(&map, &model, &pose).unwrap();
    let wrong = ViewGeometry {
        heading_deg: 0.0,
        altitude_m: 50.0,
        hfov_deg: 60.0,
        roll_deg: 0.0,
        pitch_deg: -10.0,
    };
    let c = corr(
        &level,
        &structural_image(&frame, &config, Some(&wrong)).unwrap(),
    );
    assert!(c < 0.8, "ρ = {c}");
}

#[test]
fn a_frame_over_the_map_edge_is_an_error_not_a_fake() {
    let map = atlanta();
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 64,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    let pose = Pose {
        position_m: [215.0, 0.0, 50.0],
        heading_deg: 0.0,
        roll_deg: 0.0,
        pitch_deg: 0.0,
    };
    let e = render_geometry(&map, &model, &pose).unwrap_err();
    assert!(e.to_string().contains("leaves map"), "{e}");
}
