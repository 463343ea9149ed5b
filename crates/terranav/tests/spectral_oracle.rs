//! Naive oracles for the spectral fast paths (STYLE habit 8): a direct O(n²)
//! DFT (Oppenheim & Schafer 2010, eq. 8.67) against the cached-plan real FFT
//! of FT, and a direct "extend explicitly, convolve in full, keep every other
//! sample" DWT (Mallat 2009, §7.3.1) against the filter bank of WT, on seeded
//! random signals of many lengths (odd, even, prime, 1, 2).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use terranav::Signal;
use terranav::method::fourier::{Fourier, FourierScratch};
use terranav::method::wavelet::{self, WaveletExtension, WaveletFamily};
use terranav::method::{RecognitionMethod, Wavelet, WaveletConfig};

const REL: f64 = 1e-9;

fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-3.0..3.0)).collect()
}

/// Lengths 1..=40, powers of two, primes and composites up to 1031.
fn lengths() -> Vec<usize> {
    let mut v: Vec<usize> = (1..=40).collect();
    v.extend([
        63, 64, 97, 100, 127, 128, 243, 256, 257, 509, 1000, 1024, 1031,
    ]);
    v
}

/// X_k = Σ_t x_t e^{−2πikt/n}, k = 0..=n/2, with the angle reduced modulo n
/// in integers so the twiddles are accurate for every k·t.
fn direct_dft(x: &[f64]) -> Vec<(f64, f64)> {
    let n = x.len();
    (0..=n / 2)
        .map(|k| {
            let (mut re, mut im) = (0.0, 0.0);
            for (t, &v) in x.iter().enumerate() {
                let angle = -2.0 * std::f64::consts::PI * ((k * t) % n) as f64 / n as f64;
                re += v * angle.cos();
                im += v * angle.sin();
            }
            (re, im)
        })
        .collect()
}

/// `input_scale`: the largest input magnitude, so that outputs that are zero
/// up to rounding (a detail band of a constant) are judged on the input's
/// scale.
fn assert_close(got: &[f64], want: &[f64], input_scale: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(input_scale, |m, v| m.max(v.abs()));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = REL * w.abs().max(1e-3 * scale);
        assert!((g - w).abs() <= tol, "{what}[{i}]: got {g:e} want {w:e}");
    }
}

#[test]
fn fft_equals_the_direct_dft_for_many_lengths() {
    let ft = Fourier::new();
    let mut scratch = FourierScratch::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    for n in lengths() {
        let x = random(&mut rng, n);
        let want = direct_dft(&x);
        let scale = want.iter().fold(0.0f64, |m, &(r, i)| m.max(r.hypot(i)));
        let fast = ft.rfft(&x);
        assert_eq!(fast.len(), n / 2 + 1, "n={n}");
        assert_eq!(ft.rfft_with_scratch(&x, &mut scratch), fast.as_slice());
        for (k, (c, &(re, im))) in fast.iter().zip(&want).enumerate() {
            let err = (c.re - re).hypot(c.im - im);
            let tol = REL * re.hypot(im).max(1e-3 * scale);
            assert!(err <= tol, "n={n} k={k}: |Δ| = {err:e} > {tol:e}");
        }
    }
}

#[test]
fn ft_features_equal_those_of_the_direct_dft() {
    let ft = Fourier::new();
    let mut rng = ChaCha8Rng::seed_from_u64(0xf7);
    for n in lengths() {
        let x = random(&mut rng, n);
        let mags: Vec<f64> = direct_dft(&x)
            .iter()
            .skip(1)
            .take(n / 2)
            .map(|&(r, i)| r.hypot(i))
            .collect();
        let norm = mags.iter().map(|v| v * v).sum::<f64>().sqrt();
        let want: Vec<f64> = mags
            .iter()
            .map(|v| if norm > 0.0 { v / norm } else { 0.0 })
            .collect();
        let got = ft.prepare(&Signal::new(x).unwrap());
        assert_close(&got.0, &want, 0.0, &format!("FT features n={n}"));
    }
}

#[test]
fn one_fourier_serves_many_threads() {
    let ft = Fourier::new();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let signals: Vec<Signal> = [16, 17, 1024, 31, 16, 1024, 255, 17]
        .iter()
        .map(|&n| Signal::new(random(&mut rng, n)).unwrap())
        .collect();
    let sequential: Vec<_> = signals.iter().map(|s| Fourier::new().prepare(s)).collect();
    let parallel: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = signals
            .iter()
            .map(|s| scope.spawn(|| ft.prepare(s)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(parallel, sequential);
}

/// Index into a half-sample symmetric extension by repeated reflection.
fn mirror(mut t: isize, n: isize) -> usize {
    loop {
        if t < 0 {
            t = -1 - t;
        } else if t >= n {
            t = 2 * n - 1 - t;
        } else {
            return t as usize;
        }
    }
}

/// One DWT level written the textbook way: build the extended signal as an
/// explicit array, take the full convolution with h (g), keep every other
/// sample at the mode's phase.
fn oracle_dwt(x: &[f64], family: WaveletFamily, ext: WaveletExtension) -> (Vec<f64>, Vec<f64>) {
    let (h, g) = (family.dec_lo(), family.dec_hi());
    let f = h.len();
    let conv_at = |padded: &[f64], offset: usize, i: usize, filt: &[f64]| -> f64 {
        // (padded ∗ filt)[i] with padded[k] = x̃[k − offset].
        (0..f).map(|j| filt[j] * padded[i + offset - j]).sum()
    };
    match ext {
        WaveletExtension::Symmetric => {
            // x̃ on −(F−1) ..= n + F − 2: full convolution length n + F − 1,
            // output = odd samples 1, 3, 5, …
            let n = x.len() as isize;
            let pad = f - 1;
            let padded: Vec<f64> = (-(pad as isize)..n + pad as isize)
                .map(|t| x[mirror(t, n)])
                .collect();
            let full = x.len() + f - 1;
            let odd: Vec<usize> = (1..full).step_by(2).collect();
            (
                odd.iter().map(|&i| conv_at(&padded, pad, i, h)).collect(),
                odd.iter().map(|&i| conv_at(&padded, pad, i, g)).collect(),
            )
        }
        WaveletExtension::Periodization => {
            // Pad to even length with the last sample, then wrap F samples on
            // the left; outputs at F/2, F/2 + 2, … (n' / 2 of them).
            let mut even = x.to_vec();
            if even.len() % 2 == 1 {
                even.push(*x.last().unwrap());
            }
            let m = even.len();
            let padded: Vec<f64> = (0..m + 2 * f).map(|k| even[(k + m * f - f) % m]).collect();
            let at: Vec<usize> = (0..m / 2).map(|o| f / 2 + 2 * o).collect();
            (
                at.iter().map(|&i| conv_at(&padded, f, i, h)).collect(),
                at.iter().map(|&i| conv_at(&padded, f, i, g)).collect(),
            )
        }
    }
}

#[test]
fn dwt_equals_the_direct_convolution_oracle() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xd37);
    for family in WaveletFamily::ALL {
        for ext in WaveletExtension::ALL {
            for n in lengths() {
                let x = random(&mut rng, n);
                let (a, d) = wavelet::dwt(&x, family, ext);
                let (oa, od) = oracle_dwt(&x, family, ext);
                let xs = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert_eq!(a.len(), ext.output_len(n, family.filter_len()));
                let what = format!("{family:?} {ext:?} n={n}");
                assert_close(&a, &oa, xs, &format!("cA {what}"));
                assert_close(&d, &od, xs, &format!("cD {what}"));
            }
        }
    }
}

#[test]
fn wavedec_equals_the_iterated_oracle() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xdec);
    for family in WaveletFamily::ALL {
        for ext in WaveletExtension::ALL {
            for n in [7, 8, 33, 100, 256, 1031] {
                let x = random(&mut rng, n);
                let xs = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let max = wavelet::dwt_max_level(n, family.filter_len());
                for levels in 1..=max {
                    let bands = wavelet::wavedec(&x, family, ext, Some(levels));
                    let mut approx = x.clone();
                    let mut want = Vec::new();
                    for _ in 0..levels {
                        let (a, d) = oracle_dwt(&approx, family, ext);
                        want.push(d);
                        approx = a;
                    }
                    want.push(approx);
                    want.reverse();
                    assert_eq!(bands.len(), want.len());
                    for (i, (b, w)) in bands.iter().zip(&want).enumerate() {
                        assert_close(
                            b,
                            w,
                            xs,
                            &format!("{family:?} {ext:?} n={n} L={levels} band {i}"),
                        );
                    }
                }
                // A request beyond the maximum is clamped to it.
                assert_eq!(
                    wavelet::wavedec(&x, family, ext, Some(max + 3)),
                    wavelet::wavedec(&x, family, ext, None)
                );
            }
        }
    }
}

#[test]
fn wt_method_is_usable_through_the_trait_object() {
    let wt: Box<dyn RecognitionMethod> = Box::new(Wavelet::new(WaveletConfig::default()).unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let a = Signal::new(random(&mut rng, 1024)).unwrap();
    let b = Signal::new(random(&mut rng, 1024)).unwrap();
    assert_eq!(wt.distance_signals(&a, &a), 0.0);
    assert!(wt.distance_signals(&a, &b) > 0.0);
    // Haar, periodization, max level: 10 detail bands + approximation.
    assert_eq!(wt.prepare(&a).0.len(), 22);
}
