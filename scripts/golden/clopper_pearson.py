"""Golden Clopper–Pearson 95 % intervals for io/base/calibration.rs's tests.

    python -m venv /tmp/sv && /tmp/sv/bin/pip install scipy==1.16.3
    /tmp/sv/bin/python scripts/golden/clopper_pearson.py
"""
from scipy.stats import binomtest

for k, n in [(0, 100), (3, 300), (50, 100)]:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    print(f"({k}, {n}, {ci.low:.7f}, {ci.high:.7f}),")
