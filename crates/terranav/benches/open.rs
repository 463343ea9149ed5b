//! Opening a reference base of 1,000 checkpoints (issue 12: ≤ 50 ms):
//! [`ReferenceBase::open`] of a synthetic base with the default parameters
//! (brightness and orientation, fine images read on first use), written
//! once to a temporary file (warm in the page cache after the first
//! iteration); and, for comparison, [`Recognizer::new`] on the opened base
//! (what `terranav locate` and `eval` do next).

mod common;

use criterion::{BatchSize, Criterion, criterion_main};
use terranav::io::base::{BaseParams, ReferenceBase};
use terranav::localization::{Recognizer, SearchOptions};

fn bench(c: &mut Criterion) {
    let count = 1_000;
    let params = BaseParams::new(60.0, (116, 116), 50.0).unwrap();
    let base = common::synthetic_base(count, params);
    let path =
        std::env::temp_dir().join(format!("terranav-bench-open-{}.tnav", std::process::id()));
    base.write(&path).unwrap();
    drop(base);
    let bytes = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "{count} checkpoints: {bytes} bytes, {:.1} kB per checkpoint",
        bytes as f64 / count as f64 / 1e3
    );
    let mut g = c.benchmark_group(format!("open_{count}"));
    g.sample_size(20);
    g.bench_function("open", |b| {
        b.iter(|| ReferenceBase::open(&path, None).unwrap())
    });
    let opened = ReferenceBase::open(&path, None).unwrap();
    // The clone of the opened base (its images) is made outside the timing.
    g.bench_function("recognizer_new", |b| {
        b.iter_batched(
            || opened.clone(),
            |base| Recognizer::new(base, SearchOptions::default()).unwrap(),
            BatchSize::LargeInput,
        )
    });
    g.finish();
    let _ = std::fs::remove_file(&path);
}

mod harness {
    // `criterion_group!` generates an undocumented `pub fn`.
    #![allow(missing_docs)]
    use super::bench;
    criterion::criterion_group!(benches, bench);
}

criterion_main!(harness::benches);
