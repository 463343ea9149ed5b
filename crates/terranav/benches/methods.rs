//! Benchmarks: distance of each of the six methods on prepared features (what the
//! reference-base search spends its time on), by signal length; DTW and DDTW
//! also with band 1.0 (unconstrained).
//!
//! Benchmark ids: `<code>/<len>` for the default configuration (DTW/DDTW band
//! 10 %), `<code>_full/<len>` for DTW/DDTW with band 1.0. Filter by regex:
//!
//! ```text
//! cargo bench -p terranav --bench methods -- 'am|dm|dtw'
//! cargo bench -p terranav --bench methods -- '^dtw/1024'
//! ```
//!
//! Features are prepared inside the benchmark closure (outside the timed
//! loop), so a filtered-out method is never called.

use criterion::{BenchmarkId, Criterion, black_box, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::method::dtw::DtwScratch;
use terranav::method::{Ddtw, Dtw};
use terranav::{Method, MethodConfig, Methods, RecognitionMethod, Signal};

const LENGTHS: [usize; 3] = [256, 1024, 4096];

/// A seeded random walk, z-scored like a structural signal.
fn signal(n: usize, seed: u64) -> Signal {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut v = 0.0;
    let walk: Vec<f64> = (0..n)
        .map(|_| {
            v += rng.random_range(-1.0..1.0);
            v
        })
        .collect();
    let mean = walk.iter().sum::<f64>() / n as f64;
    let sd = (walk.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    Signal::new(walk.iter().map(|x| (x - mean) / sd).collect()).expect("finite, non-empty")
}

fn bench_method(c: &mut Criterion, name: &str, method: &dyn RecognitionMethod, slow: bool) {
    let mut group = c.benchmark_group(name);
    for n in LENGTHS {
        if slow && n >= 4096 {
            // 16 M cells per call: keep the sample count small.
            group.sample_size(10);
        }
        let (a, b) = (signal(n, 1), signal(n, 2));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |bencher, _| {
            let (fa, fb) = (method.prepare(&a), method.prepare(&b));
            bencher.iter(|| method.distance(black_box(&fa), black_box(&fb)));
        });
    }
    group.finish();
}

fn methods(c: &mut Criterion) {
    let methods = Methods::new(&MethodConfig::default()).expect("default config is valid");
    for m in Method::ALL {
        bench_method(c, m.code(), methods.get(m), false);
    }
    bench_method(c, "dtw_full", &Dtw::new(1.0), true);
    bench_method(c, "ddtw_full", &Ddtw::new(1.0), true);
}

/// The allocation-free twin at the default band, for comparison with
/// `dtw/<len>` (which allocates its two rows per call).
fn dtw_with_scratch(c: &mut Criterion) {
    let dtw = Dtw::new(MethodConfig::default().dtw_band_fraction);
    let mut group = c.benchmark_group("dtw_scratch");
    for n in LENGTHS {
        let (a, b) = (signal(n, 1), signal(n, 2));
        let mut scratch = DtwScratch::with_capacity(n);
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |bencher, _| {
            bencher.iter(|| {
                dtw.distance_slices_with_scratch(
                    black_box(a.values()),
                    black_box(b.values()),
                    &mut scratch,
                )
            });
        });
    }
    group.finish();
}

mod harness {
    // `criterion_group!` generates an undocumented `pub fn`.
    #![allow(missing_docs)]
    use super::{dtw_with_scratch, methods};
    criterion::criterion_group!(benches, methods, dtw_with_scratch);
}

criterion_main!(harness::benches);
