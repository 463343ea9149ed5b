//! FT and WT against independent implementations: `numpy.fft.rfft` and
//! PyWavelets (`pywt.dwt`, `pywt.wavedec`, `pywt.dwt_max_level`), plus the
//! FT features, sub-band statistics and distances computed in numpy from the
//! documented formulas.
//!
//! The golden files are committed; regenerate them with
//! `.venv/bin/python scripts/golden/spectral_golden.py` (see its header).
//! No Python is needed to run these tests.
//!
//! Agreement is "10⁻⁹ relative": |got − want| ≤ 10⁻⁹ · max(|want|, 10⁻³ · s)
//! where s is the largest magnitude in the compared vector (so entries that
//! are zero up to rounding are judged on the vector's scale).

use serde_json::Value;
use terranav::Signal;
use terranav::method::fourier::Fourier;
use terranav::method::wavelet::{self, WaveletExtension, WaveletFamily};
use terranav::method::{Features, RecognitionMethod, Wavelet, WaveletConfig, WaveletFeatures};

const REL: f64 = 1e-9;

thread_local! {
    /// Worst |got − want| / (tolerance / 10⁻⁹) seen by this test's thread.
    static WORST: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

fn record(err: f64, base: f64) {
    if base > 0.0 {
        WORST.with(|w| w.set(w.get().max(err / base)));
    }
}

/// Prints the worst relative error of the test (`cargo test -- --nocapture`).
fn report(test: &str) {
    eprintln!(
        "{test}: worst relative error {:.2e}",
        WORST.with(|w| w.get())
    );
}

fn load(name: &str) -> Value {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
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
        record((g - w).abs(), tol / REL);
        assert!(
            (g - w).abs() <= tol,
            "{what}[{i}]: got {g:e}, want {w:e} (|Δ| = {:e} > {tol:e})",
            (g - w).abs()
        );
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn assert_scalar_close(got: f64, want: f64, what: &str) {
    let tol = REL * want.abs().max(1e-3);
    record((got - want).abs(), tol / REL);
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:e}, want {want:e}"
    );
}

fn family(name: &str) -> WaveletFamily {
    match name {
        "haar" => WaveletFamily::Haar,
        "db4" => WaveletFamily::Db4,
        _ => panic!("family {name}"),
    }
}

fn extension(name: &str) -> WaveletExtension {
    match name {
        "periodization" => WaveletExtension::Periodization,
        "symmetric" => WaveletExtension::Symmetric,
        _ => panic!("mode {name}"),
    }
}

#[test]
fn rfft_agrees_with_numpy() {
    let golden = load("fft_golden.json");
    let ft = Fourier::new();
    for case in golden["cases"].as_array().unwrap() {
        let x = floats(&case["x"]);
        let spectrum = ft.rfft(&x);
        let re: Vec<f64> = spectrum.iter().map(|c| c.re).collect();
        let im: Vec<f64> = spectrum.iter().map(|c| c.im).collect();
        // Real and imaginary parts share the spectrum's scale.
        let (want_re, want_im) = (floats(&case["rfft_re"]), floats(&case["rfft_im"]));
        let scale = want_re
            .iter()
            .chain(&want_im)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let n = x.len();
        for (k, ((g_re, g_im), (w_re, w_im))) in re
            .iter()
            .zip(&im)
            .zip(want_re.iter().zip(&want_im))
            .enumerate()
        {
            let w_abs = w_re.hypot(*w_im);
            let tol = REL * w_abs.max(1e-3 * scale).max(f64::MIN_POSITIVE);
            let err = (g_re - w_re).hypot(g_im - w_im);
            record(err, tol / REL);
            assert!(err <= tol, "n={n} bin {k}: |Δ| = {err:e} > {tol:e}");
        }
        assert_eq!(re.len(), want_re.len(), "n={n}");
    }
    report("rfft_agrees_with_numpy");
}

#[test]
fn ft_features_and_distances_agree_with_numpy() {
    let golden = load("fft_golden.json");
    let ft = Fourier::new();
    let cases = golden["cases"].as_array().unwrap();
    let features: Vec<Features> = cases
        .iter()
        .map(|case| ft.prepare(&Signal::new(floats(&case["x"])).unwrap()))
        .collect();
    for (case, got) in cases.iter().zip(&features) {
        let n = case["n"].as_u64().unwrap();
        assert_close(
            &got.0,
            &floats(&case["features"]),
            0.0,
            &format!("FT n={n}"),
        );
    }
    let distances = golden["distances"].as_array().unwrap();
    assert!(distances.len() > 50);
    for d in distances {
        let (a, b) = (
            d["a"].as_u64().unwrap() as usize,
            d["b"].as_u64().unwrap() as usize,
        );
        let want = d["distance"].as_f64().unwrap();
        let got = ft.distance(&features[a], &features[b]);
        assert_scalar_close(got, want, &format!("D_FT({a}, {b})"));
        assert_eq!(got, ft.distance(&features[b], &features[a]));
    }
    report("ft_features_and_distances_agree_with_numpy");
}

#[test]
fn wavelet_filters_and_max_levels_agree_with_pywt() {
    let golden = load("wavelet_golden.json");
    for fam in WaveletFamily::ALL {
        let f = &golden["filters"][fam.name()];
        // Same decimal digits: bit-identical.
        assert_eq!(fam.dec_lo(), floats(&f["dec_lo"]).as_slice(), "{fam:?}");
        assert_eq!(fam.dec_hi(), floats(&f["dec_hi"]).as_slice(), "{fam:?}");
    }
    for m in golden["max_levels"].as_array().unwrap() {
        let n = m["n"].as_u64().unwrap() as usize;
        let fl = m["filter_len"].as_u64().unwrap() as usize;
        assert_eq!(
            wavelet::dwt_max_level(n, fl),
            m["level"].as_u64().unwrap() as usize,
            "n={n} F={fl}"
        );
    }
    report("wavelet_filters_and_max_levels_agree_with_pywt");
}

#[test]
fn single_level_dwt_agrees_with_pywt_on_short_signals() {
    let golden = load("wavelet_golden.json");
    let cases = golden["dwt"].as_array().unwrap();
    assert!(cases.len() >= 36);
    for case in cases {
        let (w, mode) = (
            case["family"].as_str().unwrap(),
            case["mode"].as_str().unwrap(),
        );
        let x = floats(&case["x"]);
        let (ca, cd) = wavelet::dwt(&x, family(w), extension(mode));
        let xs = max_abs(&x);
        let what = format!("{w} {mode} n={}", x.len());
        assert_close(&ca, &floats(&case["ca"]), xs, &format!("cA {what}"));
        assert_close(&cd, &floats(&case["cd"]), xs, &format!("cD {what}"));
    }
    report("single_level_dwt_agrees_with_pywt_on_short_signals");
}

#[test]
fn wavedec_and_subband_stats_agree_with_pywt() {
    let golden = load("wavelet_golden.json");
    let signals = golden["signals"].as_array().unwrap();
    let cases = golden["wavedec"].as_array().unwrap();
    assert!(cases.len() > 40);
    for case in cases {
        let (w, mode) = (
            case["family"].as_str().unwrap(),
            case["mode"].as_str().unwrap(),
        );
        let level = case["level"].as_u64().unwrap() as usize;
        let x = floats(&signals[case["signal"].as_u64().unwrap() as usize]["x"]);
        let what = format!("{w} {mode} n={} level={level}", x.len());
        let bands = wavelet::wavedec(&x, family(w), extension(mode), Some(level));
        let xs = max_abs(&x);
        let want = case["coeffs"].as_array().unwrap();
        assert_eq!(bands.len(), want.len(), "{what}");
        for (i, (got, want)) in bands.iter().zip(want).enumerate() {
            assert_close(got, &floats(want), xs, &format!("{what} band {i}"));
        }
        let want_stats = floats(&case["subband_stats"]);
        assert_close(&wavelet::subband_stats(&bands), &want_stats, xs, &what);
        // The method's streaming path gives the same features.
        let wt = Wavelet::new(WaveletConfig {
            family: family(w),
            extension: extension(mode),
            levels: Some(level),
            features: WaveletFeatures::SubbandStats,
        })
        .unwrap();
        let got = wt.prepare(&Signal::new(x).unwrap());
        assert_close(&got.0, &want_stats, xs, &format!("prepare {what}"));
    }
    report("wavedec_and_subband_stats_agree_with_pywt");
}

#[test]
fn wt_distances_agree_with_numpy() {
    let golden = load("wavelet_golden.json");
    let signals = golden["signals"].as_array().unwrap();
    let distances = golden["distances"].as_array().unwrap();
    assert!(distances.len() > 60);
    for d in distances {
        let (w, mode) = (d["family"].as_str().unwrap(), d["mode"].as_str().unwrap());
        let a = Signal::new(floats(&signals[d["a"].as_u64().unwrap() as usize]["x"])).unwrap();
        let b_signal = &signals[d["b"].as_u64().unwrap() as usize];
        let b = Signal::new(floats(&b_signal[d["b_is"].as_str().unwrap()])).unwrap();
        for (features, key) in [
            (WaveletFeatures::SubbandStats, "subband_stats"),
            (WaveletFeatures::Coefficients, "coefficients"),
        ] {
            let wt = Wavelet::new(WaveletConfig {
                family: family(w),
                extension: extension(mode),
                levels: None,
                features,
            })
            .unwrap();
            let got = wt.distance_signals(&a, &b);
            let what = format!("{w} {mode} {key} n={}/{}", a.len(), b.len());
            assert_scalar_close(got, d[key].as_f64().unwrap(), &what);
        }
    }
    report("wt_distances_agree_with_numpy");
}
