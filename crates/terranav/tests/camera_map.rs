//! `[camera] map`, `band`, `stretch` of a simulation scenario: the camera
//! sees a second image co-registered with the reference base's `[map]`
//! (another sensor or band: the change of appearance of issue 11). The
//! keys parse and are validated by name and file; a frame is the camera
//! image's band at the pose's ground points (against a naive oracle
//! through the GeoTIFF's own affine transform); the defaults leave the
//! camera on the `[map]`.

use std::path::{Path, PathBuf};

use terranav::io::geotiff::RasterOptions;
use terranav::io::map::Map;
use terranav::io::tiff::Band;
use terranav::sim::camera::{CameraModel, Pose, render_geometry, render_geometry_in};
use terranav::sim::{Mission, Scenario};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/aerial")
        .join(name)
}

fn pan() -> PathBuf {
    data("spacenet_rotterdam_pan_0.5m.tif")
}

fn ms4() -> PathBuf {
    data("spacenet_rotterdam_ms4_1m.tif")
}

/// A folder of its own under the system's temporary folder.
fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("terranav-camera-map-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A scenario file in `dir` over the Rotterdam panchromatic map with a
/// short route (two checkpoints), `camera` appended to its `[camera]`
/// section; its path.
fn scenario_file(dir: &Path, camera: &str) -> PathBuf {
    std::fs::write(dir.join("route.csv"), "x_m,y_m,z_m\n-20,0,50\n20,0,50\n").unwrap();
    let text = format!(
        "[map]\npath = {:?}\n[route]\npath = \"route.csv\"\nspacing_m = 30\n[camera]\n{camera}\n",
        pan().display().to_string()
    );
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_camera_keys_parse_and_default_to_none() {
    let minimal = "[map]\npath = \"m.tif\"\n[route]\npath = \"r.csv\"\n";
    let s = Scenario::parse(minimal, Path::new("s.toml")).unwrap();
    assert_eq!(
        (s.camera.map, s.camera.band, s.camera.stretch),
        (None, None, None)
    );
    let text = format!("{minimal}[camera]\nmap = \"ms.tif\"\nband = \"nir\"\nstretch = \"max\"\n");
    let s = Scenario::parse(&text, Path::new("s.toml")).unwrap();
    assert_eq!(s.camera.map.as_deref(), Some(Path::new("ms.tif")));
    assert_eq!(s.camera.band.as_deref(), Some("nir"));
    assert_eq!(s.camera.stretch.as_deref(), Some("max"));
    // load() makes the camera map relative to the scenario's folder.
    let dir = scratch("relative");
    let path = dir.join("s.toml");
    std::fs::write(&path, &text).unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.camera.map, Some(dir.join("ms.tif")));
}

#[test]
fn a_bad_band_or_stretch_names_the_key_line_and_file() {
    let minimal = "[map]\npath = \"m.tif\"\n[route]\npath = \"r.csv\"\n";
    for (extra, key) in [
        ("band = \"infrared\"", "camera.band"),
        ("band = \"0\"", "camera.band"),
        ("stretch = \"log\"", "camera.stretch"),
        ("map = \"\"", "camera.map"),
    ] {
        let text = format!("{minimal}[camera]\n{extra}\n");
        let msg = Scenario::parse(&text, Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains(key) && msg.contains("line 6") && msg.contains("bad.toml"),
            "{extra}: {msg}"
        );
    }
}

#[test]
fn a_missing_camera_map_or_absent_band_is_refused_by_key_and_file() {
    let dir = scratch("missing");
    let path = scenario_file(&dir, "map = \"no_such_image.tif\"");
    let msg = Mission::load(&path).err().unwrap().to_string();
    assert!(
        msg.contains("camera.map")
            && msg.contains("scenario.toml")
            && msg.contains("no_such_image.tif"),
        "{msg}"
    );
    // A band the camera's image does not have: ms4 has four.
    let path = scenario_file(
        &dir,
        &format!("map = {:?}\nband = \"5\"", ms4().display().to_string()),
    );
    let msg = Mission::load(&path).err().unwrap().to_string();
    assert!(
        msg.contains("camera.band") && msg.contains("scenario.toml"),
        "{msg}"
    );
    // Without camera.map the band is the [map]'s file's: the panchromatic
    // image has no near-infrared band.
    let path = scenario_file(&dir, "band = \"nir\"");
    let msg = Mission::load(&path).err().unwrap().to_string();
    assert!(msg.contains("camera.band"), "{msg}");
}

#[test]
fn a_camera_map_that_misses_the_route_is_an_error_not_a_panic() {
    // Atlanta (UTM 16N) is an ocean away from Rotterdam (UTM 31N): the two
    // are joined through latitude and longitude and do not overlap.
    let dir = scratch("elsewhere");
    let atlanta = data("spacenet_atlanta_pan_0.5m.tif");
    let path = scenario_file(&dir, &format!("map = {:?}", atlanta.display().to_string()));
    let msg = Mission::load(&path).err().unwrap().to_string();
    assert!(
        msg.contains("camera.map")
            && msg.contains("scenario.toml")
            && msg.contains("does not cover the route"),
        "{msg}"
    );
}

#[test]
fn without_the_keys_the_camera_sees_the_map() {
    let dir = scratch("defaults");
    let mission = Mission::load(&scenario_file(&dir, "")).unwrap();
    assert!(std::ptr::eq(mission.camera_map(), mission.map()));
    let mission = Mission::load(&scenario_file(
        &dir,
        &format!("map = {:?}\nband = \"2\"", ms4().display().to_string()),
    ))
    .unwrap();
    assert!(!std::ptr::eq(mission.camera_map(), mission.map()));
    assert_eq!(mission.camera_map().path(), ms4());
}

/// The frame of a level camera at `pose` (heading ψ), by a naive oracle:
/// frame pixel (i, j) sees the ground point `right = (i − c)·h/f`,
/// `forward = −(j − c)·h/f` from the camera, east = right·cos ψ +
/// forward·sin ψ, north = −right·sin ψ + forward·cos ψ; the point's UTM
/// coordinates come from the panchromatic map, its pixel in the camera's
/// image from that image's own GeoTIFF transform (origin and pixel size),
/// sampled bilinearly from the band's grey levels.
fn oracle(frame: &Map, image: &Map, model: &CameraModel, pose: &Pose) -> Vec<f32> {
    let n = model.resolution_px;
    let grey = image.to_image().unwrap();
    let f = (n as f64 / 2.0) / (model.hfov_deg.to_radians() / 2.0).tan();
    let c = (n as f64 - 1.0) / 2.0;
    let h = pose.position_m[2];
    let (s, co) = pose.heading_deg.to_radians().sin_cos();
    let (ox, oy) = image.origin_crs();
    let (sx, sy) = image.pixel_scale_crs();
    let mut out = Vec::with_capacity(n * n);
    for j in 0..n {
        for i in 0..n {
            let right = (i as f64 - c) * h / f;
            let forward = -(j as f64 - c) * h / f;
            let e = pose.position_m[0] + right * co + forward * s;
            let nn = pose.position_m[1] - right * s + forward * co;
            let (ux, uy) = frame.crs_from_local(e, nn);
            let (col, row) = ((ux - ox) / sx, (oy - uy) / sy);
            let (i0, j0) = (col.floor() as usize, row.floor() as usize);
            let (fx, fy) = (col - i0 as f64, row - j0 as f64);
            let p = |a: usize, b: usize| f64::from(grey.get(a, b));
            let v = (1.0 - fy) * ((1.0 - fx) * p(i0, j0) + fx * p(i0 + 1, j0))
                + fy * ((1.0 - fx) * p(i0, j0 + 1) + fx * p(i0 + 1, j0 + 1));
            out.push(v as f32);
        }
    }
    out
}

#[test]
fn the_camera_renders_the_band_of_its_own_image_at_the_same_place() {
    let map = Map::open(&pan(), None).unwrap();
    let band = |b: Band| {
        let options = RasterOptions {
            band: Some(b),
            ..RasterOptions::default()
        };
        Map::open_with(&ms4(), None, &options).unwrap()
    };
    let (green, nir) = (band(Band::Index(2)), band(Band::Index(4)));
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 64,
        blur_sigma_px: 0.0,
        noise_sigma: 0.0,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    for (x, y, heading) in [(0.0, 0.0, 0.0), (-60.0, 40.0, 30.0), (70.0, -80.0, 250.0)] {
        let pose = Pose {
            position_m: [x, y, 50.0],
            heading_deg: heading,
            roll_deg: 0.0,
            pitch_deg: 0.0,
        };
        let default = render_geometry(&map, &model, &pose).unwrap();
        let g = render_geometry_in(&map, &green, &model, &pose).unwrap();
        let ir = render_geometry_in(&map, &nir, &model, &pose).unwrap();
        let differ = |a: &[f32], b: &[f32]| {
            a.iter()
                .zip(b)
                .map(|(p, q)| f64::from((p - q).abs()))
                .sum::<f64>()
                / a.len() as f64
        };
        // Another sensor and band: not the panchromatic frame.
        assert!(differ(g.pixels(), default.pixels()) > 0.02, "({x}, {y})");
        assert!(differ(g.pixels(), ir.pixels()) > 0.02, "({x}, {y})");
        for (image, frame) in [(&green, &g), (&nir, &ir)] {
            let want = oracle(&map, image, &model, &pose);
            let worst = frame
                .pixels()
                .iter()
                .zip(&want)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0f32, f32::max);
            // The renderer linearises the map transform at the pose; the
            // two grids agree to well under a pixel.
            assert!(worst < 1e-3, "({x}, {y}) heading {heading}: {worst}");
        }
    }
}

#[test]
fn an_offset_camera_reads_its_image_that_far_from_the_vehicle() {
    // `[camera] offset_m = [e, n]`: the frame at a pose is the frame of an
    // un-offset camera at the pose moved e east and n north, through the
    // co-registered multispectral image and through the map itself.
    use rand::SeedableRng;
    let dir = scratch("offset");
    let model = CameraModel {
        hfov_deg: 60.0,
        resolution_px: 64,
        blur_sigma_px: 0.0,
        noise_sigma: 0.01,
        brightness_drift: 0.0,
        contrast_drift: 0.0,
        drift_tau_s: 30.0,
    };
    let pose = Pose {
        position_m: [10.0, -15.0, 50.0],
        heading_deg: 40.0,
        roll_deg: 0.0,
        pitch_deg: 0.0,
    };
    let moved = Pose {
        position_m: [10.5, -15.25, 50.0],
        ..pose
    };
    for camera in [
        String::new(),
        format!("map = {:?}\nband = \"2\"", ms4().display().to_string()),
    ] {
        let offset = Mission::load(&scenario_file(
            &dir,
            &format!("{camera}\noffset_m = [0.5, -0.25]"),
        ))
        .unwrap();
        let plain = Mission::load(&scenario_file(&dir, &camera)).unwrap();
        let drift = terranav::sim::camera::Drift::default();
        let frame = |m: &Mission, p: &Pose| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
            m.render_frame(&model, p, &drift, &mut rng).unwrap()
        };
        let (a, b) = (frame(&offset, &pose), frame(&plain, &moved));
        assert_eq!(a.pixels(), b.pixels(), "{camera}");
        // and it is not the frame at the pose itself
        assert_ne!(a.pixels(), frame(&plain, &pose).pixels(), "{camera}");
    }
    // A non-finite or huge offset is refused by its key.
    let minimal = "[map]\npath = \"m.tif\"\n[route]\npath = \"r.csv\"\n";
    for bad in ["[1.0, nan]", "[800.0, 800.0]"] {
        let text = format!("{minimal}[camera]\noffset_m = {bad}\n");
        let msg = Scenario::parse(&text, Path::new("bad.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("camera.offset_m") && msg.contains("bad.toml"),
            "{bad}: {msg}"
        );
    }
}
