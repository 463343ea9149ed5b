#!/usr/bin/env python3
"""Golden vectors for the spectral methods FT and WT (terranav, DESIGN.md §3).

Independent implementations: numpy.fft.rfft (FT) and PyWavelets' pywt.dwt /
pywt.wavedec / pywt.dwt_max_level (WT). The FT features, the sub-band
statistics and both methods' distances are computed here in numpy from the
formulas documented in crates/terranav/src/method/fourier.rs and wavelet.rs,
not from the Rust code.

Writes
    crates/terranav/tests/data/fft_golden.json
    crates/terranav/tests/data/wavelet_golden.json
which crates/terranav/tests/golden_spectral.rs reads (no Python needed there).

Regenerate (from the repository root; pinned versions in requirements.txt):
    python3 -m venv .venv && .venv/bin/pip install -r scripts/golden/requirements.txt
    .venv/bin/python scripts/golden/spectral_golden.py
The output is deterministic (fixed seed); commit both JSON files.
"""

import json
import math
from pathlib import Path

import numpy as np
import pywt

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "crates" / "terranav" / "tests" / "data"
SEED = 20261214
ZERO_SPECTRUM_TOLERANCE = 1e-12


def signal(rng, n):
    # Six decimals: the decimal strings are exact inputs for both sides.
    return [float(v) for v in np.round(rng.standard_normal(n), 6)]


def f(v):
    """Floats as the shortest repr that round-trips (JSON numbers)."""
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


# ---------------------------------------------------------------- FT -------
def ft_features(x):
    x = np.asarray(x, dtype=float)
    n = len(x)
    m = np.abs(np.fft.rfft(x))[1 : n // 2 + 1]
    norm = math.sqrt(float(np.sum(m * m)))
    floor = ZERO_SPECTRUM_TOLERANCE * math.sqrt(n) * math.sqrt(float(np.sum(x * x)))
    if norm > floor and norm > 0.0:
        return m / norm
    return np.zeros_like(m)


def ft_distance(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    if len(a) == len(b):
        return float(np.linalg.norm(a - b))
    short, long_ = (a, b) if len(a) < len(b) else (b, a)
    p, q = len(short), len(long_)
    if p == 0:
        return float(np.linalg.norm(long_))
    # Bin j = 1..q of the longer vector at relative position j/q; the shorter
    # vector's 1-based bin b at b/p, held constant below bin 1.
    pos = np.arange(1, q + 1) * p / q
    r = np.interp(pos, np.arange(1, p + 1), short)
    norm = np.linalg.norm(r)
    r = r / norm if norm > 0 else r * 0.0
    return float(np.linalg.norm(r - long_))


def fft_golden(rng):
    lengths = [1, 2, 3, 4, 5, 8, 16, 17, 31, 64, 97, 128, 255]
    cases = []
    for n in lengths:
        x = signal(rng, n)
        spec = np.fft.rfft(np.asarray(x))
        cases.append(
            {
                "n": n,
                "x": x,
                "rfft_re": f(spec.real),
                "rfft_im": f(spec.imag),
                "features": f(ft_features(x)),
            }
        )
    # A constant and an all-zero signal: the zero vector.
    for x in ([0.25] * 12, [0.0] * 9):
        spec = np.fft.rfft(np.asarray(x))
        cases.append(
            {
                "n": len(x),
                "x": x,
                "rfft_re": f(spec.real),
                "rfft_im": f(spec.imag),
                "features": f(ft_features(x)),
            }
        )
    # Distances: every pair (equal and unequal lengths).
    distances = []
    for i in range(len(cases)):
        for j in range(i, len(cases)):
            distances.append(
                {
                    "a": i,
                    "b": j,
                    "distance": ft_distance(cases[i]["features"], cases[j]["features"]),
                }
            )
    return {
        "generator": "scripts/golden/spectral_golden.py",
        "numpy": np.__version__,
        "seed": SEED,
        "definition": "rfft = numpy.fft.rfft(x); features = |rfft[1..=n/2]| / L2 norm, "
        "zero vector if norm <= 1e-12*sqrt(n)*||x||; distance = L2 "
        "(unequal lengths: shorter interpolated at relative bin position, renormalised)",
        "cases": cases,
        "distances": distances,
    }


# ---------------------------------------------------------------- WT -------
def stats(bands):
    out = []
    for b in bands:
        b = np.asarray(b, float)
        if len(b) == 0:
            out += [0.0, 0.0]
        else:
            out += [float(np.mean(b)), float(np.std(b))]
    return out


def subband_distance(a, b):
    a, b = list(a), list(b)
    ha, ta = a[:2], a[2:]
    hb, tb = b[:2], b[2:]
    n = max(len(ha), len(hb))
    ha += [0.0] * (n - len(ha))
    hb += [0.0] * (n - len(hb))
    m = max(len(ta), len(tb))
    ta = [0.0] * (m - len(ta)) + ta  # details aligned at the finest level
    tb = [0.0] * (m - len(tb)) + tb
    d = np.asarray(ha + ta) - np.asarray(hb + tb)
    return float(np.sqrt(np.sum(d * d)))


def coefficient_distance(a, b):
    m = max(len(a), len(b))
    a = np.asarray(list(a) + [0.0] * (m - len(a)))
    b = np.asarray(list(b) + [0.0] * (m - len(b)))
    return float(np.sqrt(np.sum((a - b) ** 2)))


def wavelet_golden(rng):
    families = ["haar", "db4"]
    modes = ["periodization", "symmetric"]
    filters = {
        w: {"dec_lo": f(pywt.Wavelet(w).dec_lo), "dec_hi": f(pywt.Wavelet(w).dec_hi)}
        for w in families
    }
    max_levels = [
        {"n": n, "filter_len": fl, "level": int(pywt.dwt_max_level(n, fl))}
        for n in [0, 1, 2, 3, 6, 7, 8, 13, 14, 15, 100, 1023, 1024, 4096]
        for fl in [2, 8]
    ]
    # Single levels on short signals, including lengths below the filter
    # (boundary wrapping several times around the signal).
    dwt_cases = []
    for n in range(1, 10):
        x = signal(rng, n)
        for w in families:
            for mode in modes:
                ca, cd = pywt.dwt(x, w, mode=mode)
                dwt_cases.append(
                    {"family": w, "mode": mode, "x": x, "ca": f(ca), "cd": f(cd)}
                )
    # Multi-level decompositions.
    signals = []
    wavedec_cases = []
    for n in [2, 3, 5, 8, 13, 16, 31, 64, 100]:
        x = signal(rng, n)
        y = signal(rng, n)
        signals.append({"n": n, "x": x, "y": y})
        for w in families:
            top = pywt.dwt_max_level(n, pywt.Wavelet(w).dec_len)
            for mode in modes:
                for level in sorted({1, 2, top} & set(range(1, top + 1))):
                    bands = pywt.wavedec(x, w, mode=mode, level=level)
                    wavedec_cases.append(
                        {
                            "family": w,
                            "mode": mode,
                            "level": level,
                            "signal": len(signals) - 1,
                            "coeffs": [f(b) for b in bands],
                            "subband_stats": stats(bands),
                        }
                    )
    # Distances with default levels (dwt_max_level): x vs y of each length
    # and x of one length vs x of the next (unequal lengths and levels).
    distances = []
    for w in families:
        fl = pywt.Wavelet(w).dec_len
        for mode in modes:

            def dec(v):
                return pywt.wavedec(v, w, mode=mode, level=pywt.dwt_max_level(len(v), fl))

            pairs = [(s["x"], s["y"], i, "y", i) for i, s in enumerate(signals)]
            pairs += [
                (signals[i]["x"], signals[i + 1]["x"], i, "x", i + 1)
                for i in range(len(signals) - 1)
            ]
            for a, b, ia, kb, ib in pairs:
                da, db = dec(a), dec(b)
                distances.append(
                    {
                        "family": w,
                        "mode": mode,
                        "a": ia,
                        "b": ib,
                        "b_is": kb,
                        "subband_stats": subband_distance(stats(da), stats(db)),
                        "coefficients": coefficient_distance(
                            np.concatenate(da), np.concatenate(db)
                        ),
                    }
                )
    return {
        "generator": "scripts/golden/spectral_golden.py",
        "pywavelets": pywt.__version__,
        "numpy": np.__version__,
        "seed": SEED,
        "filters": filters,
        "max_levels": max_levels,
        "signals": signals,
        "dwt": dwt_cases,
        "wavedec": wavedec_cases,
        "distances": distances,
    }


def main():
    rng = np.random.default_rng(SEED)
    DATA.mkdir(parents=True, exist_ok=True)
    for name, data in [
        ("fft_golden.json", fft_golden(rng)),
        ("wavelet_golden.json", wavelet_golden(rng)),
    ]:
        path = DATA / name
        path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
        print(f"wrote {path.relative_to(ROOT)} ({path.stat().st_size} bytes)")


if __name__ == "__main__":
    main()
