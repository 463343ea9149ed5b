//! Cuts a timestamped frame sequence (`<time_us>.png`) from a map along a
//! route flown at constant speed, for `terranav run --frames` (used by
//! `scripts/soak_mavlink.sh`). Also writes `truth.csv` (t_us, x_m, y_m,
//! heading_deg) with the pose of every frame.
//!
//! ```sh
//! cargo run --release -p terranav-link --example cut_frames -- \
//!   MAP ROUTE.csv OUT_DIR SPEED_MPS DT_S DURATION_S ALTITUDE_M HFOV_DEG WIDTH HEIGHT
//! ```

use std::path::Path;

use terranav::io::footprint::Camera;
use terranav::io::map::Map;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() != 10 {
        return Err("usage: cut_frames MAP ROUTE OUT SPEED_MPS DT_S DURATION_S ALTITUDE_M HFOV_DEG WIDTH HEIGHT".into());
    }
    let map = Map::open(Path::new(&a[0]), None)?;
    let route: Vec<(f64, f64)> = std::fs::read_to_string(&a[1])?
        .lines()
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (v.len() >= 2).then(|| (v[0], v[1]))
        })
        .collect();
    if route.len() < 2 {
        return Err("the route needs at least two waypoints x_m,y_m".into());
    }
    let out = Path::new(&a[2]);
    std::fs::create_dir_all(out)?;
    let num = |i: usize| a[i].parse::<f64>();
    let (speed, dt, duration, altitude, hfov) = (num(3)?, num(4)?, num(5)?, num(6)?, num(7)?);
    let camera = Camera::new(hfov, a[8].parse()?, a[9].parse()?)?;
    // Arc length of each waypoint; the vehicle flies there and back.
    let mut s = vec![0.0];
    for w in route.windows(2) {
        s.push(s[s.len() - 1] + (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1));
    }
    let total = s[s.len() - 1];
    let mut truth = String::from("t_us,x_m,y_m,heading_deg\n");
    let n = (duration / dt).floor() as usize;
    for k in 0..n {
        let t = k as f64 * dt;
        let mut d = (speed * t) % (2.0 * total);
        let back = d > total;
        if back {
            d = 2.0 * total - d;
        }
        let i = s.windows(2).position(|w| d <= w[1]).unwrap_or(s.len() - 2);
        let f = (d - s[i]) / (s[i + 1] - s[i]).max(1e-9);
        let (p, q) = (route[i], route[i + 1]);
        let (x, y) = (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1));
        let (dx, dy) = if back {
            (p.0 - q.0, p.1 - q.1)
        } else {
            (q.0 - p.0, q.1 - p.1)
        };
        let heading = dx.atan2(dy).to_degrees().rem_euclid(360.0);
        let img = map.camera_view(&camera, x, y, altitude, heading)?;
        let t_us = 1_000_000 + (t * 1e6).round() as u64;
        terranav::io::frame::write_gray_png(&out.join(format!("{t_us}.png")), &img)?;
        truth.push_str(&format!("{t_us},{x:.3},{y:.3},{heading:.3}\n"));
    }
    std::fs::write(out.join("truth.csv"), truth)?;
    eprintln!("wrote {n} frames to {}", out.display());
    Ok(())
}
