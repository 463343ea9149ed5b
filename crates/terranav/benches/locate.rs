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

/// A smooth random texture of `side` pixels: white noise box-blurred (5×5,
/// separable) twice.
fn texture(side: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
    let mut v: Vec<f32> = (0..side * side)
        .map(|_| rng.random_range(0.0..1.0))
        .collect();
    let mut tmp = vec![0.0f32; side * side];
    for _ in 0..2 {
        blur(&v, &mut tmp, side, true);
        blur(&tmp, &mut v, side, false);
    }
    v
}

/// One pass of a 5-tap box blur along x or y (clamped at the borders).
fn blur(src: &[f32], dst: &mut [f32], side: usize, horizontal: bool) {
    for y in 0..side {
        for x in 0..side {
            let mut s = 0.0;
            let mut n = 0.0;
            for d in -2i64..=2 {
                let (xx, yy) = if horizontal {
                    (x as i64 + d, y as i64)
                } else {
                    (x as i64, y as i64 + d)
                };
                if xx >= 0 && yy >= 0 && (xx as usize) < side && (yy as usize) < side {
                    s += src[yy as usize * side + xx as usize];
                    n += 1.0;
                }
            }
            dst[y * side + x] = s / n;
        }
    }
}

/// `count` distinct reference images: crops of one large texture on a grid
/// 40 px apart (beyond the search range of ±25 px at the base GSD), each
/// under one of the 8 flips/rotations of the square, so no two checkpoints
/// show the same ground at a reachable offset.
fn references(count: usize, side: usize, rng: &mut ChaCha8Rng) -> Vec<GrayImage> {
    let step = 40;
    let positions = (count.div_ceil(8) as f64).sqrt().ceil() as usize;
    let big = positions * step + side;
    let tex = texture(big, rng);
    (0..count)
        .map(|i| {
            let (cell, t) = (i / 8, i % 8);
            let (x0, y0) = ((cell % positions) * step, (cell / positions) * step);
            let px: Vec<f32> = (0..side * side)
                .map(|k| {
                    let (mut x, mut y) = (k % side, k / side);
                    if t & 1 == 1 {
                        x = side - 1 - x;
                    }
                    if t & 2 == 2 {
                        y = side - 1 - y;
                    }
                    if t & 4 == 4 {
                        std::mem::swap(&mut x, &mut y);
                    }
                    tex[(y0 + y) * big + x0 + x]
                })
                .collect();
            GrayImage::new(side, side, px).unwrap()
        })
        .collect()
}

fn base(count: usize) -> (ReferenceBase, GrayImage, GrayImage) {
    let mut params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    // Queries made from structural images: brightness members only.
    params.representations = vec![terranav::imagery::Representation::Brightness];
    let methods = Methods::new(&params.method_config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let side = params.reference_px();
    let mut cps = Vec::with_capacity(count);
    for (i, img) in references(count, side, &mut rng).into_iter().enumerate() {
        let cp = Checkpoint {
            seq: i,
            x_m: i as f64 * 30.0,
            y_m: 0.0,
            z_m: 50.0,
            heading_deg: 90.0,
            distance_m: i as f64 * 30.0,
        };
        cps.push(ReferenceBase::reference_checkpoint(cp, &img, &params).unwrap());
    }
    let query = cps[count / 2].structural.clone();
    let b = ReferenceBase::from_checkpoints(params, cps, &methods).unwrap();
    // The query: the centre window of one checkpoint, shifted 3 px east and
    // 2 px north; its fine working area the same ground at the fine sampling.
    let r = b.params.search_radius_px();
    let q = terranav::imagery::window(&query, r + 3, r - 2, b.params.window_px()).unwrap();
    let reference = b.fine(count / 2).unwrap().to_gray().unwrap();
    let lf = b.params.fine_working_px();
    let f = b.params.fine_factor;
    let c = (reference.width() - lf) / 2;
    let fine = terranav::imagery::window(&reference, c + 3 * f, c - 2 * f, lf).unwrap();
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
            eprintln!(
                "{count} checkpoints: NCC P* = {} (truth {})",
                ncc.index,
                count / 2
            );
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
