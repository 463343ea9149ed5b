//! References the user chooses, end to end on the bundled SpaceNet Atlanta
//! orthophoto: `base build --flight` from a preliminary flight whose frames
//! the simulator's camera renders from the map with heading, altitude and
//! tilt (no map given to the build), `base build --checkpoints` from a
//! named lat/lon list, `base info` (table and `--json`) listing what was
//! built, and `eval` and `locate` on such bases; bad rows named by file,
//! line and field.

use std::path::{Path, PathBuf};

use terranav::imagery::{Denoise, denoise};
use terranav::io::map::Map;
use terranav::sim::camera::{CameraModel, Pose, render_geometry};

mod common;
use common::{ATLANTA, fails_with, stderr, stdout, temp_dir, terranav};

/// The preliminary flight's camera: the base's 60° field of view, 256 px.
fn flight_camera() -> CameraModel {
    CameraModel {
        hfov_deg: 60.0,
        resolution_px: 256,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    }
}

/// Writes a preliminary flight over Atlanta into `dir`: frames every 8 m
/// along y = −120 m from x = −130 m, 100 m above the ground (the base is
/// for 50 m: a frame must cover the reference square of 65.6 m whatever its
/// heading), headings along the track ± a few degrees, roll and pitch up to
/// 5°; then a blurred frame, a frame too low to cover a reference and a
/// repeated position. Returns the CSV and the frames' true poses.
pub fn write_flight(dir: &Path) -> (PathBuf, Vec<Pose>) {
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let model = flight_camera();
    let mut csv = String::from("image,x_m,y_m,z_m,heading_deg,roll_deg,pitch_deg\n");
    let mut poses = Vec::new();
    let mut add = |name: &str, pose: Pose, blur: bool, csv: &mut String| {
        let mut frame = render_geometry(&map, &model, &pose).unwrap();
        if blur {
            frame = denoise(&frame, Denoise::Gaussian { sigma_px: 4.0 }).unwrap();
        }
        terranav::io::frame::write_gray_png(&dir.join(name), &frame).unwrap();
        let [x, y, z] = pose.position_m;
        csv.push_str(&format!(
            "{name},{x},{y},{z},{},{},{}\n",
            pose.heading_deg, pose.roll_deg, pose.pitch_deg
        ));
        poses.push(pose);
    };
    for k in 0..20 {
        let pose = Pose {
            position_m: [-130.0 + 8.0 * k as f64, -120.0 + (k % 3) as f64, 100.0],
            heading_deg: 90.0 + [0.0, 7.0, -5.0, 12.0][k % 4],
            roll_deg: [0.0, 3.0, -4.0, 5.0, -2.0][k % 5],
            pitch_deg: [2.0, -3.0, 0.0, 4.0][k % 4],
        };
        add(&format!("f{k:02}.png"), pose, false, &mut csv);
    }
    let last = Pose {
        position_m: [40.0, -120.0, 100.0],
        heading_deg: 90.0,
        roll_deg: 0.0,
        pitch_deg: 0.0,
    };
    add("blurred.png", last, true, &mut csv);
    let low = Pose {
        position_m: [40.0, -60.0, 45.0],
        ..last
    };
    add("low.png", low, false, &mut csv);
    let again = Pose {
        position_m: [-129.0, -120.0, 100.0],
        ..last
    };
    add("again.png", again, false, &mut csv);
    let path = dir.join("flight.csv");
    std::fs::write(&path, csv).unwrap();
    (path, poses)
}

#[test]
fn a_base_from_the_preliminary_flight_needs_no_map_and_locates_frames() {
    let dir = temp_dir("flight");
    let (csv, _) = write_flight(&dir);
    let base = dir.join("flight.tnav");
    let base_s = base.to_str().unwrap();
    let out = terranav(&[
        "base",
        "build",
        "--decoys",
        "0",
        "--flight",
        csv.to_str().unwrap(),
        "--altitude-m",
        "50",
        "--frame-px",
        "116x116",
        "--out",
        base_s,
    ]);
    let o = stdout(&out);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(o.contains("checkpoints from the 23 frames"), "{o}");
    // Each rule skips its frame, named by file and line.
    assert!(o.contains("blurred.png (line 22): blurred"), "{o}");
    assert!(
        o.contains("low.png (line 23): its corrected view does not cover"),
        "{o}"
    );
    assert!(o.contains("again.png (line 24): too close"), "{o}");
    assert!(o.contains("f00.png (line 2)"), "{o}");

    let info = terranav(&["base", "info", base_s, "--json"]);
    assert!(info.status.success(), "{}", stderr(&info));
    let v: serde_json::Value = serde_json::from_str(&stdout(&info)).unwrap();
    assert_eq!(v["params"]["source"]["kind"], "flight");
    let cps = v["checkpoints"].as_array().unwrap();
    assert!(cps.len() >= 5, "{cps:?}");
    assert_eq!(cps[0]["name"], "f00.png");
    assert_eq!(cps[0]["x_m"], -130.0);
    assert_eq!(cps[0]["z_m"], 100.0);
    // Kept frames are at least the search range apart.
    for w in cps.windows(2) {
        let d = (w[1]["x_m"].as_f64().unwrap() - w[0]["x_m"].as_f64().unwrap())
            .hypot(w[1]["y_m"].as_f64().unwrap() - w[0]["y_m"].as_f64().unwrap());
        assert!(d >= 20.0, "{d}");
    }
    let text = stdout(&terranav(&["base", "info", base_s]));
    assert!(
        text.contains("the preliminary flight's frames flight.csv"),
        "{text}"
    );
    assert!(
        text.contains("  0 f00.png -130.00 -120.00 100.00 90.0 0.0"),
        "{text}"
    );

    // eval on the map the flight saw: frames cut near the checkpoints.
    let out = terranav(&[
        "eval",
        "--base",
        base_s,
        "--map",
        ATLANTA,
        "--trials",
        "40",
        "--negatives",
        "0",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let r: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    let ensemble = r["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|row| row["name"] == "ensemble")
        .unwrap();
    let top1 = ensemble["top1"].as_f64().unwrap();
    let error = ensemble["median_error_m"].as_f64().unwrap();
    assert!(top1 >= 0.8, "ensemble top-1 {top1} on a flight-built base");
    assert!(error < 2.0, "median error {error} m");

    // locate: a live frame at 50 m over checkpoint 2, heading 30°.
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let (x, y) = (
        cps[2]["x_m"].as_f64().unwrap() + 3.0,
        cps[2]["y_m"].as_f64().unwrap(),
    );
    let camera = terranav::io::footprint::Camera::new(60.0, 116, 116).unwrap();
    let frame = map.camera_view(&camera, x, y, 50.0, 30.0).unwrap();
    let png = dir.join("live.png");
    terranav::io::frame::write_gray_png(&png, &frame).unwrap();
    let out = terranav(&[
        "locate",
        base_s,
        png.to_str().unwrap(),
        "--heading-deg",
        "30",
        "--altitude-m",
        "50",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let f: serde_json::Value = serde_json::from_str(&stdout(&out)).unwrap();
    assert_eq!(f["fix"]["seq"], 2, "{f}");
    let (fx, fy) = (
        f["fix"]["x_m"].as_f64().unwrap(),
        f["fix"]["y_m"].as_f64().unwrap(),
    );
    assert!(
        (fx - x).hypot(fy - y) < 2.0,
        "fix ({fx}, {fy}) vs ({x}, {y})"
    );
}

#[test]
fn a_base_at_listed_checkpoints_keeps_their_order_and_names() {
    let dir = temp_dir("listed");
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let mut csv = String::from("name,lat,lon\n");
    let points = [
        (-100.0, -100.0),
        (-60.0, -90.0),
        (-20.0, -100.0),
        (20.0, -60.0),
        (60.0, -20.0),
    ];
    for (i, (x, y)) in points.iter().enumerate() {
        let (lat, lon) = map.lat_lon_from_local(*x, *y).unwrap();
        csv.push_str(&format!("cp-{i},{lat:.9},{lon:.9}\n"));
    }
    let list = dir.join("checkpoints.csv");
    std::fs::write(&list, csv).unwrap();
    let base = dir.join("listed.tnav");
    let base_s = base.to_str().unwrap();
    let out = terranav(&[
        "base",
        "build",
        "--decoys",
        "0",
        "--map",
        ATLANTA,
        "--checkpoints",
        list.to_str().unwrap(),
        "--altitude-m",
        "50",
        "--out",
        base_s,
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        stdout(&out).contains("5 checkpoints from"),
        "{}",
        stdout(&out)
    );
    let info = terranav(&["base", "info", base_s, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&info)).unwrap();
    assert_eq!(v["params"]["source"]["kind"], "checkpoints");
    let cps = v["checkpoints"].as_array().unwrap();
    for (i, (x, y)) in points.iter().enumerate() {
        assert_eq!(cps[i]["name"], format!("cp-{i}"));
        assert!(
            (cps[i]["x_m"].as_f64().unwrap() - x).abs() < 1e-3,
            "{}",
            cps[i]
        );
        assert!(
            (cps[i]["y_m"].as_f64().unwrap() - y).abs() < 1e-3,
            "{}",
            cps[i]
        );
        assert_eq!(cps[i]["z_m"], 50.0);
    }
    // Heading towards the next checkpoint: from cp-0 to cp-1 is east-north-east.
    let h0 = cps[0]["heading_deg"].as_f64().unwrap();
    assert!((h0 - 40f64.atan2(10.0).to_degrees()).abs() < 0.01, "{h0}");
    let out = terranav(&[
        "eval",
        "--base",
        base_s,
        "--map",
        ATLANTA,
        "--trials",
        "30",
        "--negatives",
        "0",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));

    // Bad rows are named by file, line and field.
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x_m,y_m,name\n0,0,a\n10,ten,b\n").unwrap();
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--checkpoints",
            bad.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--out",
            base_s,
        ],
        &["bad.csv:3", "column 2 (y_m)", "\"ten\" is not a number"],
    );
    std::fs::write(&bad, "x_m,y_m,height\n0,0,50\n").unwrap();
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--checkpoints",
            bad.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--out",
            base_s,
        ],
        &["bad.csv:1", "x_m,y_m[,z_m][,name]"],
    );
    // A checkpoint whose reference leaves the map is named.
    std::fs::write(&bad, "x_m,y_m,name\n0,0,a\n220,0,edge\n").unwrap();
    fails_with(
        &[
            "base",
            "build",
            "--decoys",
            "0",
            "--map",
            ATLANTA,
            "--checkpoints",
            bad.to_str().unwrap(),
            "--altitude-m",
            "50",
            "--out",
            base_s,
        ],
        &["checkpoint 1 \"edge\"", "leaves map"],
    );
    // The previous base is untouched.
    assert!(terranav(&["base", "info", base_s]).status.success());
}
