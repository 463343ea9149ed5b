//! Benchmark: a full adequacy assessment (families at steps 2 and 4, n = 5
//! on each side, six methods, C1–C5, Φ, M*, w) of one 64×64 base cut from a
//! real aerial image, single-threaded.
//!
//! ```text
//! cargo bench -p terranav --bench adequacy
//! ```

use criterion::{Criterion, black_box, criterion_main};
use terranav::adequacy::{self, AdequacyConfig};
use terranav::family;
use terranav::io::frame::read_gray;
use terranav::{MethodConfig, Methods, SignalConfig};

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/aerial/spacenet_atlanta_pan_0.5m.tif"
    );
    let img = read_gray(std::path::Path::new(path)).expect("bundled image");
    let base = family::resize_area(&family::crop(&img, 0, 0, 900, 900).expect("crop"), 64, 64)
        .expect("resize");
    let signal = SignalConfig::default();
    let methods = Methods::new(&MethodConfig::default()).expect("methods");
    let config = AdequacyConfig::default();
    c.bench_function("assess_64x64_six_methods_steps_2_4_n5", |b| {
        b.iter(|| adequacy::assess(black_box(&base), &signal, &methods, &config).expect("assess"))
    });
}

/// The benchmark group: 30 samples (one assessment is ~0.1 s).
fn benches() {
    let mut c = Criterion::default().sample_size(30).configure_from_args();
    bench(&mut c);
}

criterion_main!(benches);
