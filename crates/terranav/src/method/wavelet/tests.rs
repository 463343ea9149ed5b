//! Unit tests of the parent module.

use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const R2: f64 = std::f64::consts::FRAC_1_SQRT_2;

fn random(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-2.0..2.0)).collect()
}

fn all_configs() -> Vec<WaveletConfig> {
    let mut v = Vec::new();
    for family in WaveletFamily::ALL {
        for extension in WaveletExtension::ALL {
            for features in [WaveletFeatures::SubbandStats, WaveletFeatures::Coefficients] {
                for levels in [None, Some(1), Some(3), Some(40)] {
                    v.push(WaveletConfig {
                        family,
                        extension,
                        levels,
                        features,
                    });
                }
            }
        }
    }
    v
}

#[test]
fn haar_on_a_known_vector_matches_the_hand_computation() {
    let x = [4.0, 2.0, 5.0, 5.0, 1.0, 3.0, 0.0, 2.0];
    let bands = wavedec(
        &x,
        WaveletFamily::Haar,
        WaveletExtension::Periodization,
        None,
    );
    // Level 1: pairwise sums and differences over √2.
    let a1 = [6.0 * R2, 10.0 * R2, 4.0 * R2, 2.0 * R2];
    let d1 = [2.0 * R2, 0.0, -2.0 * R2, -2.0 * R2];
    // Level 2 on a1: (6+10)/2, (4+2)/2 and (6−10)/2, (4−2)/2.
    let a2 = [8.0, 3.0];
    let d2 = [-2.0, 1.0];
    // Level 3 on a2.
    let a3 = [11.0 * R2];
    let d3 = [5.0 * R2];
    let (got_a1, _) = dwt(&x, WaveletFamily::Haar, WaveletExtension::Periodization);
    let (got_a2, _) = dwt(&a1, WaveletFamily::Haar, WaveletExtension::Periodization);
    for (got, want) in [(&got_a1[..], &a1[..]), (&got_a2[..], &a2[..])] {
        assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-14));
    }
    let want: [&[f64]; 4] = [&a3, &d3, &d2, &d1];
    assert_eq!(bands.len(), 4);
    for (got, want) in bands.iter().zip(want) {
        assert_eq!(got.len(), want.len());
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-14, "{got:?} vs {want:?}");
        }
    }
    // Sub-band statistics of the same decomposition.
    let stats = subband_stats(&bands);
    assert!((stats[0] - 11.0 * R2).abs() < 1e-14 && stats[1] == 0.0);
    assert!((stats[4] + 0.5).abs() < 1e-14 && (stats[5] - 1.5).abs() < 1e-14);
    // Symmetric mode at an odd length: x̃ = x₀ | x₀ x₁ x₂ | x₂.
    let (a, d) = dwt(
        &[1.0, 2.0, 4.0],
        WaveletFamily::Haar,
        WaveletExtension::Symmetric,
    );
    assert_eq!(a.len(), 2);
    assert!((a[0] - 3.0 * R2).abs() < 1e-15 && (a[1] - 8.0 * R2).abs() < 1e-15);
    assert!((d[0] + R2).abs() < 1e-15 && d[1].abs() < 1e-15);
    // Periodization at an odd length pads with the last sample.
    let (a, d) = dwt(
        &[1.0, 2.0, 4.0],
        WaveletFamily::Haar,
        WaveletExtension::Periodization,
    );
    assert!((a[1] - 8.0 * R2).abs() < 1e-15 && d[1].abs() < 1e-15);
}

#[test]
fn periodization_preserves_energy() {
    // Parseval for an orthogonal transform (Mallat 2009, Thm 7.7): for
    // n = 2^k every level halves exactly, so Σ bands² = Σ x².
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for family in WaveletFamily::ALL {
        for n in [8, 64, 256, 1024] {
            let x = random(&mut rng, n);
            let energy: f64 = x.iter().map(|v| v * v).sum();
            for levels in [Some(1), None] {
                let bands = wavedec(&x, family, WaveletExtension::Periodization, levels);
                let e: f64 = bands.iter().flatten().map(|v| v * v).sum();
                assert!((e - energy).abs() < 1e-10 * energy, "{family:?} n={n}");
            }
        }
    }
}

#[test]
fn filters_are_orthonormal_quadrature_mirrors() {
    for family in WaveletFamily::ALL {
        let (h, g) = (family.dec_lo(), family.dec_hi());
        let f = h.len();
        assert!((h.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((h.iter().sum::<f64>() - 2f64.sqrt()).abs() < 1e-12);
        for k in 0..f {
            let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
            assert_eq!(g[k], sign * h[f - 1 - k]);
        }
    }
}

#[test]
fn max_level_matches_pywt_rule() {
    assert_eq!(dwt_max_level(1024, 2), 10);
    assert_eq!(dwt_max_level(1024, 8), 7);
    assert_eq!(dwt_max_level(14, 8), 1);
    assert_eq!(dwt_max_level(13, 8), 0);
    assert_eq!(dwt_max_level(7, 8), 0);
    assert_eq!(dwt_max_level(6, 8), 0);
    assert_eq!(dwt_max_level(1, 2), 0);
    assert_eq!(dwt_max_level(0, 2), 0);
    assert_eq!(dwt_max_level(5, 1), 0);
}

#[test]
fn levels_are_validated_and_clamped() {
    let bad = |levels| WaveletConfig {
        levels,
        ..WaveletConfig::default()
    };
    for levels in [Some(0), Some(65), Some(usize::MAX)] {
        match Wavelet::new(bad(levels)) {
            Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, "wavelet.levels"),
            other => panic!("{levels:?}: {other:?}"),
        }
    }
    let cfg = bad(Some(64));
    assert!(cfg.validate().is_ok());
    assert_eq!(cfg.levels_for(1000), 9);
    assert_eq!(bad(Some(3)).levels_for(1000), 3);
    assert_eq!(bad(None).levels_for(1), 0);
    let one = wavedec(
        &[2.5],
        WaveletFamily::Db4,
        WaveletExtension::Symmetric,
        Some(5),
    );
    assert_eq!(one, vec![vec![2.5]]);
    assert_eq!(
        wavedec(
            &[],
            WaveletFamily::Haar,
            WaveletExtension::Periodization,
            None
        ),
        vec![Vec::<f64>::new()]
    );
}

#[test]
fn wt_distances_are_zero_for_identical_symmetric_and_finite() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let lengths = [1, 2, 3, 7, 8, 33, 100, 256];
    for config in all_configs() {
        let wt = Wavelet::new(config.clone()).unwrap();
        for &p in &lengths {
            let a = wt.prepare(&Signal::new(random(&mut rng, p)).unwrap());
            assert_eq!(wt.distance(&a, &a), 0.0);
            for &q in &lengths {
                let b = wt.prepare(&Signal::new(random(&mut rng, q)).unwrap());
                let d = wt.distance(&a, &b);
                assert!(d.is_finite() && d >= 0.0, "{config:?} {p} {q}");
                assert_eq!(d, wt.distance(&b, &a));
                if p == q {
                    assert!(d > 0.0, "{config:?} {p}");
                }
            }
        }
        // A constant signal: no NaN either.
        let c = wt.prepare(&Signal::new(vec![3.0; 50]).unwrap());
        assert!(c.0.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn streaming_features_equal_features_of_the_full_decomposition() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut scratch = WaveletScratch::new();
    for config in all_configs() {
        let wt = Wavelet::new(config.clone()).unwrap();
        for n in [1, 5, 64, 99] {
            let x = random(&mut rng, n);
            let want = match config.features {
                WaveletFeatures::SubbandStats => subband_stats(&wt.wavedec(&x)),
                WaveletFeatures::Coefficients => wt.wavedec(&x).concat(),
            };
            let s = Signal::new(x).unwrap();
            assert_eq!(wt.prepare_with_scratch(&s, &mut scratch).0, want);
            assert_eq!(wt.prepare(&s).0, want);
        }
    }
}

#[test]
fn extreme_but_finite_signals_scale_exactly_and_never_give_nan() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let x = random(&mut rng, 100);
    for config in all_configs() {
        let wt = Wavelet::new(config.clone()).unwrap();
        let f = wt.prepare(&Signal::new(x.clone()).unwrap());
        for gain in [2f64.powi(400), 2f64.powi(-400)] {
            let g = Signal::new(x.iter().map(|v| v * gain).collect()).unwrap();
            let fg = wt.prepare(&g);
            let back: Vec<f64> = fg.0.iter().map(|v| v / gain).collect();
            assert_eq!(back, f.0, "{config:?} gain {gain:e}");
        }
        let huge = Signal::new(x.iter().map(|v| v * 1e307).collect()).unwrap();
        let fh = wt.prepare(&huge);
        assert!(fh.0.iter().all(|v| !v.is_nan()), "{config:?}");
        assert_eq!(wt.distance(&fh, &fh), 0.0);
        assert!(!wt.distance(&fh, &f).is_nan());
    }
}

#[test]
fn unequal_feature_vectors_align_levels_from_the_finest() {
    // a: [cA(μ,σ), cD2(μ,σ), cD1(μ,σ)], b: [cA(μ,σ), cD1(μ,σ)].
    let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    let b = [1.0, 1.0, 5.0, 8.0];
    // (2−1)² + (3² + 4²) + 0 + (6−8)² = 1 + 25 + 4.
    assert!((subband_distance(&a, &b) - 30f64.sqrt()).abs() < 1e-15);
    assert_eq!(subband_distance(&a, &b), subband_distance(&b, &a));
    assert_eq!(subband_distance(&[], &[]), 0.0);
    assert_eq!(subband_distance(&[3.0], &[]), 3.0);
    assert_eq!(coefficient_distance(&[3.0, 4.0], &[]), 5.0);
    assert_eq!(coefficient_distance(&[1.0, 4.0], &[1.0]), 4.0);
}
