//! Locating one frame (signals already made) against synthetic bases of
//! 1,000 and 10,000 checkpoints with all six methods and the offset search,
//! single-threaded: the two-stage search pruned (exact within its
//! shortlist), brute force on the same shortlist, and the NCC baseline on the
//! same query (1,000 only).
//!
//! `locate_pose_*`: a camera frame (cut from a checkpoint's reference image)
//! against bases of the default representations (brightness and
//! orientation members), with the pose search at its default σ (5°, 5 %):
//! query preparation, the search and the metric fix, as `terranav locate`
//! times a frame.

mod common;

use criterion::{Criterion, criterion_main};
use terranav::GrayImage;
use terranav::imagery::ViewGeometry;
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::localization::{Recognizer, SearchOptions};

fn base(count: usize) -> (ReferenceBase, GrayImage, GrayImage) {
    let mut params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    // Queries made from structural images: brightness members only.
    params.representations = vec![terranav::imagery::Representation::Brightness];
    let b = common::synthetic_base(count, params);
    let query = b.checkpoints[count / 2].structural.clone();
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

/// The pose-search benches: per base size, a frame of checkpoint
/// `count / 2` at heading 0 (the camera's 116 px at the base GSD cut from its
/// reference image, 3 px east and 2 px south of the centre).
fn bench_pose(c: &mut Criterion) {
    for count in [1_000usize, 10_000] {
        let params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
        let (b, reference) = common::synthetic_base_keeping(count, params, count / 2);
        let (w, h) = (b.params.frame_width_px, b.params.frame_height_px);
        let (x0, y0) = (
            (reference.width() - w) / 2 + 3,
            (reference.height() - h) / 2 + 2,
        );
        let px: Vec<f32> = (0..w * h)
            .map(|k| reference.get(x0 + k % w, y0 + k / w))
            .collect();
        let frame = GrayImage::new(w, h, px).unwrap();
        let view = ViewGeometry::level(0.0, 50.0, 60.0);
        let rec = Recognizer::new(b, SearchOptions::default()).unwrap();
        let q = rec.query(&frame, &view).unwrap();
        let (fix, r) = rec.locate(&q).unwrap();
        eprintln!(
            "{count} checkpoints, pose search: stage 1 kept {} of {}; P* = {} (truth {}), heading correction {:.2}°, scale {:.4}",
            r.stats.shortlisted,
            r.stats.checkpoints,
            r.candidates[0].index,
            count / 2,
            fix.heading_correction_deg,
            fix.scale_correction,
        );
        let mut g = c.benchmark_group(format!("locate_pose_{count}"));
        g.sample_size(10);
        g.bench_function("pruned", |bch| {
            bch.iter(|| {
                let q = rec.query(&frame, &view).unwrap();
                rec.locate(&q).unwrap()
            })
        });
        g.finish();
    }
}

fn bench(c: &mut Criterion) {
    bench_pose(c);
    for count in [1_000usize, 10_000] {
        let (b, q, fine) = base(count);
        let pruned = Recognizer::new(b.clone(), SearchOptions::default()).unwrap();
        let query = pruned
            .query_from_structural_and_fine(q.clone(), fine)
            .unwrap();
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
        // The same answer (checkpoint, D_A bits, offset, pose; the members
        // not compared carry NaN distances, so not the whole candidates).
        let answer = |c: &[terranav::localization::Candidate]| -> Vec<_> {
            c.iter()
                .map(|c| (c.index, c.d_a.to_bits(), c.offset_px, c.pose))
                .collect()
        };
        assert_eq!(
            answer(&brute.recognize(&query).candidates),
            answer(&r.candidates)
        );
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
