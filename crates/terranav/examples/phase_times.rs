//! Scratch: time the phases of one localisation (not committed).
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;
use terranav::ViewGeometry;
use terranav::io::base::ReferenceBase;
use terranav::io::footprint::Camera;
use terranav::io::map::Map;
use terranav::localization::{Recognizer, SearchOptions};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let t0 = Instant::now();
    let base = ReferenceBase::open(std::path::Path::new(&a[1]), None).unwrap();
    eprintln!("open {:.1} ms", t0.elapsed().as_secs_f64() * 1e3);
    let map = Map::open(std::path::Path::new(&a[2]), None).unwrap();
    let rec = Recognizer::new(base, SearchOptions::default()).unwrap();
    let p = rec.base().params.clone();
    let camera = Camera::new(p.hfov_deg, p.frame_width_px, p.frame_height_px).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut tq, mut tr, mut tl, mut tn, mut n) = (0.0, 0.0, 0.0, 0.0, 0);
    for _ in 0..200 {
        let i = rng.random_range(0..rec.base().checkpoints.len());
        let c = rec.base().checkpoints[i].checkpoint;
        let h = rng.random_range(0.0..360.0);
        let Ok(frame) = map.camera_view(&camera, c.x_m + 5.0, c.y_m - 3.0, p.altitude_m, h) else {
            continue;
        };
        let view = ViewGeometry::level(h, p.altitude_m, p.hfov_deg);
        let t = Instant::now();
        let Ok(q) = rec.query(&frame, &view) else {
            continue;
        };
        tq += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = rec.recognize(&q);
        tr += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = rec.locate(&q).unwrap();
        tl += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let _ = rec.locate_ncc(&q).unwrap();
        tn += t.elapsed().as_secs_f64();
        n += 1;
    }
    let ms = |t: f64| 1e3 * t / n as f64;
    println!(
        "n={n} query {:.3} ms, recognize {:.3} ms, locate {:.3} ms (fix {:.3}), ncc {:.3} ms",
        ms(tq),
        ms(tr),
        ms(tl),
        ms(tl - tr),
        ms(tn)
    );
}
