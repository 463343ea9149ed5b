//! The simulator's scenario reads maps as GIS users have them: `[map]
//! band` and `stretch` (a band the map does not have named with its key and
//! line), and `[base] flight`, a base made from a preliminary flight's
//! frames instead of cut from the map (its checkpoints are the kept
//! frames' positions, in flight order).

use std::path::{Path, PathBuf};

use terranav::io::map::Map;
use terranav::sim::Mission;
use terranav::sim::camera::{CameraModel, Pose, render_geometry};

const ATLANTA: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../data/aerial/spacenet_atlanta_pan_0.5m.tif"
);

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "terranav-scenario-sources-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A scenario over Atlanta with a 160 m route along y = −120 m and `extra`
/// TOML appended.
fn scenario(dir: &Path, map_extra: &str, extra: &str) -> PathBuf {
    std::fs::write(
        dir.join("route.csv"),
        "x_m,y_m,z_m\n-120,-120,50\n40,-120,50\n",
    )
    .unwrap();
    let path = dir.join("scenario.toml");
    std::fs::write(
        &path,
        format!(
            "[map]\npath = \"{ATLANTA}\"\n{map_extra}\n[route]\npath = \"route.csv\"\nspacing_m = 30\n{extra}"
        ),
    )
    .unwrap();
    path
}

#[test]
fn a_band_or_stretch_the_map_cannot_take_is_named_with_its_key_and_line() {
    let dir = temp("band");
    let err = Mission::load(&scenario(&dir, "band = \"nir\"", ""))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("map.band") && err.contains("line 3") && err.contains("nir"),
        "{err}"
    );
    let err = Mission::load(&scenario(&dir, "stretch = \"log\"", ""))
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("map.stretch") && err.contains("line 3"),
        "{err}"
    );
    // The map's own band by index is the default reading.
    let by_index = Mission::load(&scenario(&dir, "band = \"1\"", "")).unwrap();
    let default = Mission::load(&scenario(&dir, "", "")).unwrap();
    assert_eq!(by_index.checkpoints(), default.checkpoints());
}

#[test]
fn a_base_from_the_preliminary_flight_gives_the_missions_checkpoints() {
    let dir = temp("flight");
    let map = Map::open(Path::new(ATLANTA), None).unwrap();
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 256,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    // Frames every 10 m along the route, 100 m up (a frame must cover the
    // 50 m base's reference whatever its heading), the third one repeated.
    let mut csv = String::from("image,x_m,y_m,z_m,heading_deg\n");
    let mut xs = Vec::new();
    for k in 0..17 {
        let x = -120.0 + 10.0 * k as f64;
        let pose = Pose {
            position_m: [x, -120.0, 100.0],
            heading_deg: 90.0 + [0.0, 6.0, -4.0][k % 3],
            roll_deg: 0.0,
            pitch_deg: 0.0,
        };
        let frame = render_geometry(&map, &model, &pose).unwrap();
        let name = format!("f{k:02}.png");
        terranav::io::frame::write_gray_png(&dir.join(&name), &frame).unwrap();
        csv.push_str(&format!("{name},{x},-120,100,{}\n", pose.heading_deg));
        xs.push(x);
    }
    csv.push_str("f02.png,-99,-120,100,90\n");
    std::fs::write(dir.join("flight.csv"), &csv).unwrap();
    let path = scenario(
        &dir,
        "",
        "[flight]\naltitude_m = 50\n[base]\nflight = \"flight.csv\"\nmin_separation_m = 15\n",
    );
    let mission = Mission::load(&path).unwrap();
    let cps = mission.checkpoints();
    // Every other frame is kept (10 m apart < 15 m), the repeat skipped.
    let kept: Vec<f64> = cps.iter().map(|c| c.x_m).collect();
    let expected: Vec<f64> = xs.iter().step_by(2).copied().collect();
    assert_eq!(kept, expected, "{cps:?}");
    assert!(cps.iter().all(|c| c.y_m == -120.0 && c.z_m == 100.0));
    assert!(cps.iter().enumerate().all(|(i, c)| c.seq == i));

    // A flight CSV that does not read is named by its key.
    std::fs::write(dir.join("flight.csv"), "image,x_m\nf00.png,0\n").unwrap();
    let err = Mission::load(&path).err().unwrap().to_string();
    assert!(
        err.contains("base.flight") && err.contains("flight.csv"),
        "{err}"
    );
}
