//! Shared helpers for the base and localisation tests: a seeded synthetic
//! textured map and a small base on it; the bundled Atlanta orthophoto and
//! a 3 × 3 grid base on it.
#![allow(dead_code)]

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::GrayImage;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::map::Map;
use terranav::io::route::{Checkpoint, Route, Waypoint};

/// A seeded map of `side` pixels at 0.5 m/px: a sum of random blobs (smooth,
/// non-periodic texture).
pub fn synthetic_map(side: usize, seed: u64) -> Map {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = vec![0.0f32; side * side];
    for _ in 0..(side * side / 60) {
        let cx = rng.random_range(0.0..side as f64);
        let cy = rng.random_range(0.0..side as f64);
        let r = rng.random_range(1.5..8.0);
        let a = rng.random_range(-1.0..1.0);
        let (x0, x1) = (
            (cx - 3.0 * r).max(0.0) as usize,
            ((cx + 3.0 * r) as usize).min(side),
        );
        let (y0, y1) = (
            (cy - 3.0 * r).max(0.0) as usize,
            ((cy + 3.0 * r) as usize).min(side),
        );
        for y in y0..y1 {
            for x in x0..x1 {
                let d2 = ((x as f64 - cx).powi(2) + (y as f64 - cy).powi(2)) / (r * r);
                data[y * side + x] += (a * (-d2).exp()) as f32;
            }
        }
    }
    let image = GrayImage::new(side, side, data).unwrap();
    Map::from_image("synthetic.png", image, None, 0.5).unwrap()
}

/// Small parameters: 64×64 camera, hfov 60°, altitude giving 0.5 m/px, N = 16.
pub fn small_params() -> BaseParams {
    let altitude_m = 16.0 / 30f64.to_radians().tan();
    let mut p = BaseParams::new(60.0, (64, 64), altitude_m).unwrap();
    p.signal.size = 16;
    p
}

/// A straight west–east route through the map's middle with checkpoints
/// every `spacing_m`.
pub fn checkpoints(map: &Map, spacing_m: f64, margin_m: f64) -> Vec<Checkpoint> {
    let [x0, y0, x1, y1] = map.bounds_m();
    let ym = 0.5 * (y0 + y1);
    let route = Route::new(vec![
        Waypoint {
            x_m: x0 + margin_m,
            y_m: ym - 20.0,
            z_m: 30.0,
        },
        Waypoint {
            x_m: x1 - margin_m,
            y_m: ym - 20.0,
            z_m: 30.0,
        },
        Waypoint {
            x_m: x1 - margin_m,
            y_m: ym + 20.0,
            z_m: 30.0,
        },
        Waypoint {
            x_m: x0 + margin_m,
            y_m: ym + 20.0,
            z_m: 30.0,
        },
    ])
    .unwrap();
    route.checkpoints(spacing_m).unwrap()
}

/// A base on a 300×300 synthetic map.
pub fn small_base(seed: u64) -> (Map, ReferenceBase) {
    let map = synthetic_map(300, seed);
    let cps = checkpoints(&map, 12.0, 30.0);
    let base = ReferenceBase::build(&map, &cps, &small_params(), |_, _| {}).unwrap();
    (map, base)
}

/// The bundled SpaceNet Atlanta orthophoto (0.5 m/px).
pub fn atlanta() -> Map {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/aerial/spacenet_atlanta_pan_0.5m.tif");
    Map::open(&path, None).unwrap()
}

/// A base of nine checkpoints 40 m apart on a 3 × 3 grid around the map
/// centre, built with `params`.
pub fn grid_base(map: &Map, params: &BaseParams) -> ReferenceBase {
    ReferenceBase::build(map, &grid_checkpoints(40.0, 50.0), params, |_, _| {}).unwrap()
}

/// A 3 × 3 grid of checkpoints `spacing_m` apart about the map centre, at
/// `z_m`.
pub fn grid_checkpoints(spacing_m: f64, z_m: f64) -> Vec<Checkpoint> {
    (0..9)
        .map(|i| Checkpoint {
            seq: i,
            x_m: -spacing_m + spacing_m * (i % 3) as f64,
            y_m: -spacing_m + spacing_m * (i / 3) as f64,
            z_m,
            heading_deg: 0.0,
            distance_m: spacing_m * i as f64,
        })
        .collect()
}

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("terranav-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
