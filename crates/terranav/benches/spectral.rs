//! FT and WT: `prepare` (FFT with a cached plan; multi-level DWT) and
//! `distance` on prepared features, for signal lengths 256, 1024, 4096.
//!
//! `cargo bench -p terranav --bench spectral`

// `criterion_group!` defines an undocumented `pub fn`.
#![allow(missing_docs)]

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::Signal;
use terranav::method::fourier::{Fourier, FourierScratch};
use terranav::method::wavelet::{WaveletExtension, WaveletFamily, WaveletScratch};
use terranav::method::{RecognitionMethod, Wavelet, WaveletConfig, WaveletFeatures};

const LENGTHS: [usize; 3] = [256, 1024, 4096];

fn signal(rng: &mut ChaCha8Rng, n: usize) -> Signal {
    Signal::new((0..n).map(|_| rng.random_range(-2.0..2.0)).collect()).unwrap()
}

fn fourier(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let ft = Fourier::with_lengths(&LENGTHS);
    let mut group = c.benchmark_group("ft");
    for n in LENGTHS {
        let (a, b) = (signal(&mut rng, n), signal(&mut rng, n));
        let mut scratch = FourierScratch::new();
        group.bench_with_input(BenchmarkId::new("prepare", n), &a, |bench, s| {
            bench.iter(|| ft.prepare_with_scratch(black_box(s), &mut scratch))
        });
        group.bench_with_input(BenchmarkId::new("rfft", n), &a, |bench, s| {
            bench.iter(|| ft.rfft_with_scratch(black_box(s.values()), &mut scratch)[1])
        });
        let (fa, fb) = (ft.prepare(&a), ft.prepare(&b));
        group.bench_with_input(
            BenchmarkId::new("distance", n),
            &(fa, fb),
            |bench, (x, y)| bench.iter(|| ft.distance(black_box(x), black_box(y))),
        );
    }
    group.finish();
}

fn wavelet(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let configs = [
        (
            "haar-per-stats",
            WaveletFamily::Haar,
            WaveletExtension::Periodization,
            WaveletFeatures::SubbandStats,
        ),
        (
            "db4-sym-stats",
            WaveletFamily::Db4,
            WaveletExtension::Symmetric,
            WaveletFeatures::SubbandStats,
        ),
        (
            "db4-sym-coeffs",
            WaveletFamily::Db4,
            WaveletExtension::Symmetric,
            WaveletFeatures::Coefficients,
        ),
    ];
    let mut group = c.benchmark_group("wt");
    for n in LENGTHS {
        let (a, b) = (signal(&mut rng, n), signal(&mut rng, n));
        for (name, family, extension, features) in configs {
            let wt = Wavelet::new(WaveletConfig {
                family,
                extension,
                levels: None,
                features,
            })
            .unwrap();
            let mut scratch = WaveletScratch::new();
            group.bench_with_input(
                BenchmarkId::new(format!("prepare/{name}"), n),
                &a,
                |bench, s| bench.iter(|| wt.prepare_with_scratch(black_box(s), &mut scratch)),
            );
            let (fa, fb) = (wt.prepare(&a), wt.prepare(&b));
            group.bench_with_input(
                BenchmarkId::new(format!("distance/{name}"), n),
                &(fa, fb),
                |bench, (x, y)| bench.iter(|| wt.distance(black_box(x), black_box(y))),
            );
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_millis(800));
    targets = fourier, wavelet
}
criterion_main!(benches);
