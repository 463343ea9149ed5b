//! The fast DTW / DDTW paths against naive oracles on seeded random signals
//! (STYLE habit 8).
//!
//! Oracles, each written from the definition and sharing no code with the
//! library:
//! - `naive_dtw`: the full (n+1)×(m+1) accumulated-cost matrix with the
//!   straightforward recurrence, the band tested cell by cell with the
//!   predicate `|i(m−1) − j(n−1)| ≤ r·max(n−1, m−1)`;
//! - `brute_force_dtw`: the minimum over *all* warping paths, enumerated, for
//!   tiny signals (checks the recurrence itself);
//! - `naive_derivative`: the Keogh–Pazzani formula per sample.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::method::derivative::derivative_estimate;
use terranav::method::dtw::{DtwScratch, envelope, lb_keogh, lb_kim};
use terranav::method::{Amplitude, Ddtw, Derivative, Dtw, Method};
use terranav::{Features, RecognitionMethod, Signal};

const BANDS: [f64; 4] = [0.05, 0.1, 0.3, 1.0];

/// Lengths (n, m), equal and unequal, including 1 and 2.
const LENGTHS: [(usize, usize); 22] = [
    (1, 1),
    (2, 2),
    (3, 3),
    (5, 5),
    (8, 8),
    (16, 16),
    (31, 31),
    (64, 64),
    (100, 100),
    (257, 257),
    (1, 2),
    (2, 1),
    (1, 7),
    (7, 1),
    (2, 50),
    (50, 2),
    (3, 10),
    (64, 100),
    (100, 64),
    (99, 100),
    (257, 190),
    (32, 256),
];

/// A random walk (the kind of signal DTW meets in profiles) or white noise.
fn random_signal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    if rng.random_bool(0.5) {
        let mut v = 0.0;
        (0..n)
            .map(|_| {
                v += rng.random_range(-1.0..1.0);
                v
            })
            .collect()
    } else {
        (0..n).map(|_| rng.random_range(-2.0..2.0)).collect()
    }
}

/// The band radius, from the definition: ceil(f·L) with L = max(n, m),
/// at least 1, at most L (the 1e-9 absorbs f·L landing a hair above an
/// integer, e.g. 0.3·10).
fn oracle_radius(f: f64, n: usize, m: usize) -> usize {
    let l = n.max(m);
    ((f * l as f64 - 1e-9).ceil() as usize).clamp(1, l)
}

fn in_band(i: usize, j: usize, n: usize, m: usize, r: usize) -> bool {
    let lhs = (i as i128 * (m as i128 - 1) - j as i128 * (n as i128 - 1)).abs();
    lhs <= r as i128 * (n.max(m) as i128 - 1)
}

/// Full-matrix DTW within the band of radius `r`.
fn naive_dtw(a: &[f64], b: &[f64], r: usize) -> f64 {
    let (n, m) = (a.len(), b.len());
    let mut d = vec![vec![f64::INFINITY; m + 1]; n + 1];
    d[0][0] = 0.0;
    for i in 1..=n {
        for j in 1..=m {
            if in_band(i - 1, j - 1, n, m, r) {
                let cost = (a[i - 1] - b[j - 1]).powi(2);
                let best = d[i - 1][j - 1].min(d[i - 1][j]).min(d[i][j - 1]);
                d[i][j] = cost + best;
            }
        }
    }
    d[n][m].sqrt()
}

/// Minimum over every warping path (steps (1,0), (0,1), (1,1)) inside the
/// band, enumerated recursively: exponential, for tiny inputs only.
fn brute_force_dtw(a: &[f64], b: &[f64], r: usize) -> f64 {
    fn walk(a: &[f64], b: &[f64], r: usize, i: usize, j: usize, acc: f64) -> f64 {
        let (n, m) = (a.len(), b.len());
        if !in_band(i, j, n, m, r) {
            return f64::INFINITY;
        }
        let acc = acc + (a[i] - b[j]).powi(2);
        if i == n - 1 && j == m - 1 {
            return acc;
        }
        let mut best = f64::INFINITY;
        if i + 1 < n && j + 1 < m {
            best = best.min(walk(a, b, r, i + 1, j + 1, acc));
        }
        if i + 1 < n {
            best = best.min(walk(a, b, r, i + 1, j, acc));
        }
        if j + 1 < m {
            best = best.min(walk(a, b, r, i, j + 1, acc));
        }
        best
    }
    walk(a, b, r, 0, 0, 0.0).sqrt()
}

fn naive_derivative(q: &[f64]) -> Vec<f64> {
    let n = q.len();
    match n {
        1 => vec![0.0],
        2 => vec![q[1] - q[0]; 2],
        _ => (0..n)
            .map(|t| {
                let t = t.clamp(1, n - 2);
                ((q[t] - q[t - 1]) + (q[t + 1] - q[t - 1]) / 2.0) / 2.0
            })
            .collect(),
    }
}

fn assert_close(fast: f64, oracle: f64, what: &str) {
    let scale = oracle.abs().max(1e-300);
    assert!(
        fast == oracle || (fast - oracle).abs() <= 1e-12 * scale,
        "{what}: fast {fast} vs oracle {oracle}"
    );
}

#[test]
fn dtw_radius_matches_the_definition() {
    for f in BANDS.into_iter().chain([0.01, 0.2, 0.25, 0.5, 0.7]) {
        let dtw = Dtw::new(f);
        for (n, m) in LENGTHS {
            assert_eq!(
                dtw.radius(n, m),
                oracle_radius(f, n, m),
                "f={f} n={n} m={m}"
            );
        }
        for n in 1..200 {
            assert_eq!(dtw.radius(n, n), oracle_radius(f, n, n));
        }
    }
}

#[test]
fn banded_dtw_equals_the_full_matrix_oracle() {
    let mut rng = ChaCha8Rng::seed_from_u64(20260101);
    let mut scratch = DtwScratch::new();
    for f in BANDS {
        let dtw = Dtw::new(f);
        for (n, m) in LENGTHS {
            for _ in 0..3 {
                let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
                let r = oracle_radius(f, n, m);
                let oracle = naive_dtw(&a, &b, r);
                let what = format!("f={f} n={n} m={m}");
                assert!(oracle.is_finite(), "{what}: no path in the band");
                assert_close(dtw.distance_slices(&a, &b), oracle, &what);
                // Same additions and minima as the recurrence: bit for bit.
                assert_eq!(dtw.distance_slices(&a, &b), oracle, "{what}");
                // The scratch twin, reused across lengths, agrees bit for bit.
                let with_scratch = dtw.distance_slices_with_scratch(&a, &b, &mut scratch);
                assert_eq!(with_scratch, dtw.distance_slices(&a, &b), "{what}");
                // Symmetric exactly.
                assert_eq!(dtw.distance_slices(&b, &a), with_scratch, "{what}");
            }
        }
    }
}

#[test]
fn full_band_dtw_is_unconstrained_dtw() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (n, m) in LENGTHS {
        let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
        // Radius L covers every cell.
        let unconstrained = naive_dtw(&a, &b, usize::MAX / 4);
        assert_close(Dtw::new(1.0).distance_slices(&a, &b), unconstrained, "full");
    }
}

#[test]
fn the_recurrence_is_the_minimum_over_all_warping_paths() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for n in 1..=6 {
        for m in 1..=6 {
            for f in BANDS {
                let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
                let r = oracle_radius(f, n, m);
                let brute = brute_force_dtw(&a, &b, r);
                assert_close(naive_dtw(&a, &b, r), brute, "oracle vs paths");
                assert_close(Dtw::new(f).distance_slices(&a, &b), brute, "fast vs paths");
            }
        }
    }
}

#[test]
fn early_abandoning_equals_the_oracle_when_the_cutoff_is_not_below_it() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut scratch = DtwScratch::with_capacity(300);
    let factors = [0.0, 0.25, 0.5, 0.9, 0.999_999, 1.0, 1.000_001, 1.5, 10.0];
    for f in BANDS {
        let dtw = Dtw::new(f);
        for (n, m) in LENGTHS {
            let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
            let oracle = naive_dtw(&a, &b, oracle_radius(f, n, m));
            let exact = dtw.distance_slices(&a, &b);
            for k in factors {
                let cutoff = k * exact;
                let got = dtw.distance_with_cutoff(&a, &b, cutoff, &mut scratch);
                let what = format!("f={f} n={n} m={m} cutoff={k}·d");
                if cutoff >= exact {
                    assert_eq!(got, exact, "{what}");
                    assert_close(got, oracle, &what);
                } else {
                    assert!(got == f64::INFINITY || got >= cutoff, "{what}: {got}");
                }
            }
            let never = dtw.distance_with_cutoff(&a, &b, f64::INFINITY, &mut scratch);
            assert_eq!(never, exact);
        }
    }
}

#[test]
fn early_abandoning_does_abandon_far_signals() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let a = random_signal(&mut rng, 512);
    let b: Vec<f64> = a.iter().map(|v| v + 100.0).collect();
    let mut scratch = DtwScratch::new();
    let dtw = Dtw::new(0.1);
    // Every cell of row 0 already costs ≥ 100² > 1.
    assert_eq!(
        dtw.distance_with_cutoff(&a, &b, 1.0, &mut scratch),
        f64::INFINITY
    );
}

#[test]
fn derivative_estimate_equals_the_formula() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for n in 1..70 {
        let q = random_signal(&mut rng, n);
        let fast = derivative_estimate(&q);
        let naive = naive_derivative(&q);
        assert_eq!(fast, naive, "n={n}");
    }
}

#[test]
fn ddtw_equals_the_oracle_over_the_derivative() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    for f in BANDS {
        let ddtw = Ddtw::new(f);
        for (n, m) in LENGTHS {
            let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
            let oracle = naive_dtw(
                &naive_derivative(&a),
                &naive_derivative(&b),
                oracle_radius(f, n, m),
            );
            let (sa, sb) = (Signal::new(a).unwrap(), Signal::new(b).unwrap());
            assert_close(ddtw.distance_signals(&sa, &sb), oracle, "ddtw");
        }
    }
}

#[test]
fn lower_bounds_never_exceed_the_oracle() {
    let mut rng = ChaCha8Rng::seed_from_u64(1234);
    for f in BANDS {
        let dtw = Dtw::new(f);
        for n in [1, 2, 3, 10, 33, 128] {
            for _ in 0..10 {
                let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, n));
                let r = oracle_radius(f, n, n);
                let oracle = naive_dtw(&a, &b, r);
                assert!(lb_kim(&a, &b) <= oracle);
                assert!(lb_keogh(&a, &envelope(&b, r)) <= oracle);
                assert!(lb_keogh(&b, &dtw.envelope(&a)) <= oracle);
                // A near-copy makes the bounds tight, not only valid.
                let c: Vec<f64> = a.iter().map(|v| v + 1e-3).collect();
                let d = naive_dtw(&a, &c, r);
                assert!(lb_keogh(&c, &dtw.envelope(&a)) <= d);
            }
        }
        for (n, m) in LENGTHS {
            let (a, b) = (random_signal(&mut rng, n), random_signal(&mut rng, m));
            assert!(lb_kim(&a, &b) <= naive_dtw(&a, &b, oracle_radius(f, n, m)));
        }
    }
}

/// One harness for the four time-domain methods (STYLE habit 9): d(a, a) = 0,
/// d ≥ 0, symmetry, never NaN, documented offset behaviour.
#[test]
fn time_domain_methods_satisfy_the_distance_properties() {
    let methods: [(Method, Box<dyn RecognitionMethod>); 4] = [
        (Method::Amplitude, Box::new(Amplitude)),
        (Method::Derivative, Box::new(Derivative)),
        (Method::Dtw, Box::new(Dtw::new(0.1))),
        (Method::Ddtw, Box::new(Ddtw::new(0.1))),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for (method, d) in &methods {
        assert_eq!(d.method(), *method);
        for (n, m) in LENGTHS {
            let a = Signal::new(random_signal(&mut rng, n)).unwrap();
            let b = Signal::new(random_signal(&mut rng, m)).unwrap();
            let (fa, fb) = (d.prepare(&a), d.prepare(&b));
            assert_eq!(d.distance(&fa, &fa), 0.0, "{method} n={n}");
            let ab = d.distance(&fa, &fb);
            assert!(ab >= 0.0 && ab.is_finite(), "{method} {ab}");
            assert_eq!(ab, d.distance(&fb, &fa), "{method} symmetry");
            // Derivative methods ignore a level offset.
            let raised = Signal::new(a.values().iter().map(|v| v + 3.0).collect()).unwrap();
            let off = d.distance_signals(&a, &raised);
            match method {
                Method::Derivative | Method::Ddtw => assert!(off < 1e-12, "{method} {off}"),
                Method::Amplitude => assert!((off - 3.0).abs() < 1e-12, "{method} {off}"),
                _ => assert!(off > 0.0, "{method} {off}"),
            }
        }
        // Hand-built empty features do not panic.
        let empty = Features(Vec::new());
        assert_eq!(d.distance(&empty, &empty), 0.0);
        assert_eq!(d.distance(&empty, &Features(vec![1.0])), f64::INFINITY);
    }
}
