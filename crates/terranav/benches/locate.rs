//! Locating one frame (signals already made) against synthetic bases of
//! 1,000 and 10,000 checkpoints with all six methods and the offset search,
//! single-threaded: the two-stage search pruned (exact within its
//! shortlist), brute force on the same shortlist, and the NCC baseline on the
//! same query (1,000 only).

use criterion::{Criterion, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::GrayImage;
use terranav::Methods;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::route::Checkpoint;
use terranav::localization::{Recognizer, SearchOptions};

/// Smooth random texture: white noise box-blurred twice.
fn texture(side: usize, rng: &mut ChaCha8Rng) -> GrayImage {
    let mut v: Vec<f32> = (0..side * side)
        .map(|_| rng.random_range(0.0..1.0))
        .collect();
    for _ in 0..2 {
        let src = v.clone();
        for y in 0..side {
            for x in 0..side {
                let mut s = 0.0;
                let mut n = 0.0;
                for dy in -2i64..=2 {
                    for dx in -2i64..=2 {
                        let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                        if xx >= 0 && yy >= 0 && (xx as usize) < side && (yy as usize) < side {
                            s += src[yy as usize * side + xx as usize];
                            n += 1.0;
                        }
                    }
                }
                v[y * side + x] = s / n;
            }
        }
    }
    GrayImage::new(side, side, v).unwrap()
}

fn base(count: usize) -> (ReferenceBase, GrayImage, GrayImage) {
    let params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    let methods = Methods::new(&params.method_config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let side = params.reference_px();
    // A pool of textures reused across checkpoints keeps memory bounded; the
    // search does the same work whatever the images.
    let pool: Vec<GrayImage> = (0..50).map(|_| texture(side, &mut rng)).collect();
    let mut cps = Vec::with_capacity(count);
    for i in 0..count {
        let cp = Checkpoint {
            seq: i,
            x_m: i as f64 * 30.0,
            y_m: 0.0,
            z_m: 50.0,
            heading_deg: 90.0,
            distance_m: i as f64 * 30.0,
        };
        let mut img = pool[i % pool.len()].clone();
        if i >= pool.len() {
            // Make repeats distinct: a different flip per round.
            let (w, px) = (img.width(), img.pixels().to_vec());
            let round = i / pool.len();
            let flipped: Vec<f32> = (0..w * w)
                .map(|k| {
                    let (x, y) = (k % w, k / w);
                    let (x, y) = match round % 4 {
                        1 => (w - 1 - x, y),
                        2 => (x, w - 1 - y),
                        3 => (y, x),
                        _ => (x, y),
                    };
                    px[y * w + x] + 0.01 * (round as f32)
                })
                .collect();
            img = GrayImage::new(w, w, flipped).unwrap();
        }
        cps.push(ReferenceBase::reference_checkpoint(cp, img, &params, &methods).unwrap());
    }
    let query = cps[count / 2].structural.clone();
    let reference = cps[count / 2].reference.clone();
    let b = ReferenceBase::from_checkpoints(params, cps, &methods).unwrap();
    // The query: the centre window of one checkpoint, shifted 3 px east and
    // 2 px north; its fine working area the same ground at the base GSD.
    let r = b.params.search_radius_px();
    let q = terranav::io::base::window(&query, r + 3, r - 2, b.params.window_px()).unwrap();
    let lf = b.params.working_px();
    let scale = lf as f64 / b.params.window_px() as f64;
    let c = (reference.width() - lf) as f64 / 2.0;
    let fine = terranav::io::base::window(
        &reference,
        (c + 3.0 * scale).round() as usize,
        (c - 2.0 * scale).round() as usize,
        lf,
    )
    .unwrap();
    (b, q, fine)
}

fn bench(c: &mut Criterion) {
    for count in [1_000usize, 10_000] {
        let (b, q, fine) = base(count);
        let pruned = Recognizer::new(b.clone(), SearchOptions::default()).unwrap();
        let mut query = pruned.query_from_structural(q.clone()).unwrap();
        query.fine = Some(fine);
        let r = pruned.recognize(&query);
        let s = r.stats;
        eprintln!(
            "{count} checkpoints: stage 1 kept {} of {}; the lower bounds pruned {} of those before DTW, {} of {} DTW windows abandoned; P* = {} (truth {})",
            s.shortlisted,
            s.checkpoints,
            s.pruned,
            s.abandoned,
            s.dtw_evaluations,
            r.candidates[0].index,
            count / 2
        );
        let mut g = c.benchmark_group(format!("locate_{count}"));
        g.sample_size(10);
        g.bench_function("pruned", |bch| bch.iter(|| pruned.recognize(&query)));
        let brute = Recognizer::new(
            b.clone(),
            SearchOptions {
                pruning: false,
                ..SearchOptions::default()
            },
        )
        .unwrap();
        assert_eq!(brute.recognize(&query).candidates, r.candidates);
        g.bench_function("brute_force", |bch| bch.iter(|| brute.recognize(&query)));
        drop(brute);
        // The NCC baseline on the same frame (its reference spectra are
        // made on first use, outside the timing); at 10,000 checkpoints
        // they would take ~2.8 GB, so only at 1,000.
        if count <= 1_000 {
            let ncc = pruned.locate_ncc(&query).unwrap();
            eprintln!("{count} checkpoints: NCC P* = {} (truth {})", ncc.index, count / 2);
            g.bench_function("ncc", |bch| bch.iter(|| pruned.locate_ncc(&query)));
        }
        g.finish();
        drop(pruned);
        drop(b);
    }
}

mod harness {
    // `criterion_group!` generates an undocumented `pub fn`.
    #![allow(missing_docs)]
    use super::bench;
    criterion::criterion_group!(benches, bench);
}

criterion_main!(harness::benches);
