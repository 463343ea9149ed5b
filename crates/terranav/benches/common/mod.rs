//! Synthetic reference bases for the benches (`locate`, `open`): distinct
//! smooth random textures, one per checkpoint.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::GrayImage;
use terranav::Methods;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::io::route::Checkpoint;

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

/// A base of `count` checkpoints 30 m apart with `params`, their
/// references from [`references`] (seed 7).
pub fn synthetic_base(count: usize, params: BaseParams) -> ReferenceBase {
    synthetic_base_keeping(count, params, 0).0
}

/// [`synthetic_base`] and the reference image (at the base GSD) of
/// checkpoint `keep`, to cut camera frames from.
#[allow(dead_code)] // not every bench uses both
pub fn synthetic_base_keeping(
    count: usize,
    params: BaseParams,
    keep: usize,
) -> (ReferenceBase, GrayImage) {
    let methods = Methods::new(&params.method_config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let side = params.reference_px();
    let mut kept = None;
    let cps = references(count, side, &mut rng)
        .into_iter()
        .enumerate()
        .map(|(i, img)| {
            let cp = Checkpoint {
                seq: i,
                x_m: i as f64 * 30.0,
                y_m: 0.0,
                z_m: 50.0,
                heading_deg: 90.0,
                distance_m: i as f64 * 30.0,
            };
            let c = ReferenceBase::reference_checkpoint(cp, &img, &params).unwrap();
            if i == keep {
                kept = Some(img);
            }
            c
        })
        .collect();
    let base = ReferenceBase::from_checkpoints(params, cps, &methods).unwrap();
    (base, kept.unwrap())
}
