//! Locating one frame (signals already made) against synthetic bases of
//! 1,000 and 10,000 checkpoints with all six methods and the offset search,
//! single-threaded: the two-stage search pruned (exact within its
//! shortlist), brute force on the same shortlist, and the NCC baseline on the
//! same query (1,000 only).

mod common;

use criterion::{Criterion, criterion_main};
use terranav::GrayImage;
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
