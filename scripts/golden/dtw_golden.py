#!/usr/bin/env python3
"""Golden DTW / DDTW vectors from dtaidistance, an independent implementation.

Writes crates/terranav/tests/data/dtw_golden.json, read by
crates/terranav/tests/golden_dtw.rs (which needs no Python).

REGENERATE (from the repository root):

    python3 -m venv .venv && .venv/bin/pip install -r scripts/golden/requirements.txt
    .venv/bin/python scripts/golden/dtw_golden.py
    cargo test -p terranav --test golden_dtw

or, once the venv exists, in one step (the test runs this script first):

    REGENERATE=1 cargo test -p terranav --test golden_dtw

The output is deterministic (fixed seed, pinned versions), so regenerating
with the pinned requirements gives the same file.

What dtaidistance computes (read in dtaidistance 2.3.13, dtw.py `distance`
and lib/DTAIDistanceC/DTAIDistanceC/dd_dtw.c `dtw_distance`, and checked by
the assertions below):

* Cost: inner_dist="squared euclidean" (the default) is (s1[i] - s2[j])**2,
  accumulated as d + min(diag, up, left) (no penalty), and the result is
  sqrt of the last cell: our DTW exactly. Checked: window=1 on equal lengths
  (the diagonal only) gives the Euclidean distance, and a naive numpy
  full-matrix DTW gives the same values.
* Window: for row i, columns j in
  [max(0, i - max(0, r - c) - window + 1), min(c, i + max(0, c - r) + window))
  with r = len(s1), c = len(s2). For equal lengths this is |i - j| <= window - 1,
  so terranav's Sakoe-Chiba radius R is dtaidistance's window = R + 1.
  For unequal lengths dtaidistance widens the band by |r - c| on one side of
  the unscaled diagonal, while terranav's band follows the scaled diagonal
  (|i(m-1) - j(n-1)| <= R max(n-1, m-1)); the two agree only when both are
  the whole matrix, so unequal lengths are compared with window=None (full)
  against terranav's band_fraction = 1.0.
* terranav's radius: R = clamp(ceil(band_fraction * max(n, m) - 1e-9), 1, L).
* Both the pure-Python path (use_c=False, `dtw.distance`) and the C path
  (`dtw.distance_fast`) are recorded, and asserted to agree to 1e-12.
* DDTW: dtaidistance has preprocessing.derivative, with the Keogh-Pazzani
  interior formula but one-sided differences at the ends (d0 = q1 - q0),
  whereas terranav copies the ends from the neighbours (d0 = d1). So the
  derivative is computed here in numpy with terranav's ends (asserted equal
  to dtaidistance's in the interior), and dtaidistance's DTW is run on it.
"""

import json
import math
import pathlib
import sys

import numpy as np
import dtaidistance
from dtaidistance import dtw, preprocessing

SEED = 20261214
BANDS = [0.05, 0.1, 0.3, 1.0]
EQUAL_LENGTHS = [16, 64, 256]
UNEQUAL_LENGTHS = [(1, 5), (2, 7), (16, 20), (64, 48), (100, 256), (256, 255)]

OUT = (
    pathlib.Path(__file__).resolve().parents[2]
    / "crates"
    / "terranav"
    / "tests"
    / "data"
    / "dtw_golden.json"
)


def radius(band_fraction, n, m):
    """terranav's Sakoe-Chiba radius (Dtw::radius)."""
    L = max(n, m)
    return min(max(math.ceil(band_fraction * L - 1e-9), 1), L)


def kp_derivative(q):
    """Keogh-Pazzani derivative with terranav's ends (derivative_estimate)."""
    q = np.asarray(q, dtype=np.double)
    n = len(q)
    if n == 1:
        return np.zeros(1)
    if n == 2:
        return np.full(2, q[1] - q[0])
    d = np.empty(n)
    d[1:-1] = ((q[1:-1] - q[:-2]) + (q[2:] - q[:-2]) / 2) / 2
    d[0] = d[1]
    d[-1] = d[-2]
    return d


def naive_dtw(a, b, r):
    """Full-matrix DTW with |i - j| <= r (equal lengths) - a check of the mapping."""
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(max(1, i - r), min(m, i + r) + 1):
            D[i, j] = (a[i - 1] - b[j - 1]) ** 2 + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    return math.sqrt(D[n, m])


def both(a, b, window):
    """dtaidistance's pure-Python and C results, asserted to agree."""
    py = dtw.distance(a, b, window=window, use_c=False)
    c = dtw.distance_fast(a, b, window=window)
    assert abs(py - c) <= 1e-12 * max(1.0, abs(py)), (py, c)
    return float(py), float(c)


def to_json(out):
    """JSON with one line per signal, derivative and case (small, diffable)."""
    lines = ["{"]
    items = list(out.items())
    for k, (key, value) in enumerate(items):
        comma = "," if k + 1 < len(items) else ""
        if isinstance(value, dict):
            inner = [f"  {json.dumps(name)}: {json.dumps(v)}" for name, v in value.items()]
            lines.append(f"  {json.dumps(key)}: {{")
            lines.append(",\n".join(inner))
            lines.append(f"  }}{comma}")
        elif isinstance(value, list):
            lines.append(f"  {json.dumps(key)}: [")
            lines.append(",\n".join(f"    {json.dumps(v)}" for v in value))
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}{comma}")
    lines.append("}")
    return "\n".join(lines) + "\n"


def main():
    rng = np.random.default_rng(SEED)
    signals = {}

    def make(name, n):
        if name.startswith("walk"):
            v = np.cumsum(rng.uniform(-1.0, 1.0, n))
        else:
            v = rng.standard_normal(n)
        signals[name] = v
        return name

    cases = []

    def case(na, nb, band_fraction, window):
        a, b = signals[na], signals[nb]
        da, db = kp_derivative(a), kp_derivative(b)
        dtw_py, dtw_c = both(a, b, window)
        ddtw_py, ddtw_c = both(da, db, window)
        cases.append(
            {
                "a": na,
                "b": nb,
                "band_fraction": band_fraction,
                "radius": radius(band_fraction, len(a), len(b)),
                "window": window,
                "dtw_python": dtw_py,
                "dtw_c": dtw_c,
                "ddtw_python": ddtw_py,
                "ddtw_c": ddtw_c,
            }
        )

    for n in EQUAL_LENGTHS:
        for kind in ["walk", "noise"]:
            na, nb = make(f"{kind}{n}a", n), make(f"{kind}{n}b", n)
            a, b = signals[na], signals[nb]
            # Squared cost, square root at the end: window=1 is Euclidean.
            eu = both(a, b, 1)[0]
            assert abs(eu - math.sqrt(np.sum((a - b) ** 2))) <= 1e-12 * eu
            for f in BANDS:
                r = radius(f, n, n)
                window = r + 1
                if n <= 64:
                    ref = naive_dtw(a, b, r)
                    got = both(a, b, window)[0]
                    assert abs(ref - got) <= 1e-12 * ref, (n, f, ref, got)
                case(na, nb, f, window)
            # window=None is the whole matrix, as band_fraction = 1.0.
            assert both(a, b, None) == both(a, b, radius(1.0, n, n) + 1)

    for n, m in UNEQUAL_LENGTHS:
        na, nb = make(f"walk{n}x{m}a", n), make(f"walk{n}x{m}b", m)
        case(na, nb, 1.0, None)
        case(nb, na, 1.0, None)

    # terranav's derivative matches dtaidistance's in the interior.
    for v in signals.values():
        if len(v) >= 3:
            theirs = preprocessing.derivative(v)
            assert np.array_equal(theirs[1:-1], kp_derivative(v)[1:-1])

    derivatives = {
        name: kp_derivative(v).tolist() for name, v in signals.items() if len(v) <= 64
    }

    out = {
        "about": "DTW/DDTW golden values from dtaidistance; see scripts/golden/dtw_golden.py",
        "generator": "scripts/golden/dtw_golden.py",
        "seed": SEED,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "dtaidistance": dtaidistance.__version__,
        "paths": "dtw_python: dtw.distance(use_c=False); dtw_c: dtw.distance_fast (C)",
        "window_mapping": "equal lengths: window = radius + 1; unequal: window = null (full) vs band_fraction 1.0",
        "signals": {k: v.tolist() for k, v in signals.items()},
        "derivatives": derivatives,
        "cases": cases,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(to_json(out))
    print(f"wrote {OUT} ({len(cases)} cases)")


if __name__ == "__main__":
    main()
