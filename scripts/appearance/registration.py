#!/usr/bin/env python3
"""How far the WorldView-2 multispectral Rotterdam image sits from the
panchromatic one it is meant to be co-registered with: the shift of each
multispectral band against the panchromatic image averaged 2 x 2 to the same
1 m pixels, by phase correlation (OpenCV phaseCorrelate, Hanning window,
the whole square), after checking that the two files declare the same
ground. Prints, per band, the shift of its content east and south (m) and
the `[camera] offset_m` that reads the band where the panchromatic image
has the ground (docs/closed-loop.md).

Usage: .venv/bin/python scripts/appearance/registration.py
(rasterio as pinned in scripts/gis/requirements.txt, numpy and
opencv-python-headless as in scripts/bench/requirements.txt: the venv that
scripts/test.sh and scripts/bench/vs_opencv.sh make.)
"""
import sys
from pathlib import Path

import cv2
import numpy as np
import rasterio

ROOT = Path(__file__).resolve().parents[2]
PAN = ROOT / "data/aerial/spacenet_rotterdam_pan_0.5m.tif"
MS = ROOT / "data/aerial/spacenet_rotterdam_ms4_1m.tif"
BANDS = {1: "blue", 2: "green", 3: "red", 4: "nir"}


def shift(reference, moving, rounds=4):
    """(dx, dy) px such that `moving` is `reference` moved dx right and dy
    down, by phase correlation with a Hanning window, refined: `moving`
    moved back by the estimate (bicubic) and the residual measured again,
    `rounds` times (a single estimate is biased towards 0 by about a tenth
    of the shift on a windowed, smooth image)."""
    window = cv2.createHanningWindow(reference.shape[::-1], cv2.CV_64F)
    dx = dy = 0.0
    for _ in range(rounds):
        back = np.float64([[1, 0, dx], [0, 1, dy]])
        undone = cv2.warpAffine(
            moving, back, moving.shape[::-1], flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_REFLECT,
        )
        (rx, ry), _ = cv2.phaseCorrelate(reference, undone, window)
        dx, dy = dx + rx, dy + ry
    return dx, dy


def zscore(a):
    a = a.astype(np.float64)
    return (a - a.mean()) / a.std()


def main():
    # The sign convention of phaseCorrelate, checked on a known shift.
    rng = np.random.default_rng(1)
    big = cv2.GaussianBlur(rng.standard_normal((160, 160)), (0, 0), 1.5)
    test = big[10:138, 10:138]
    for want in [(3.0, 2.0), (0.4, -0.3)]:
        # the content moved want[0] px right and want[1] px down
        to = np.float64([[1, 0, want[0]], [0, 1, want[1]]])
        moved = cv2.warpAffine(big, to, big.shape[::-1], flags=cv2.INTER_CUBIC)[10:138, 10:138]
        dx, dy = shift(test, moved)
        print(f"check: a known shift of {want} px measured {dx:+.3f}, {dy:+.3f}")
        if abs(dx - want[0]) > 0.05 or abs(dy - want[1]) > 0.05:
            sys.exit(f"phase correlation gave {dx:.3f}, {dy:.3f} for a shift of {want}")
    with rasterio.open(PAN) as pan, rasterio.open(MS) as ms:
        if pan.crs != ms.crs or any(
            abs(a - b) > 0.05 for a, b in zip(pan.bounds, ms.bounds)
        ):
            sys.exit(f"the two files declare different ground: {pan.bounds} {ms.bounds}")
        print(f"declared corners within {max(abs(a - b) for a, b in zip(pan.bounds, ms.bounds)):.3f} m")
        p = pan.read(1).astype(np.float64)
        h, w = p.shape[0] // 2 * 2, p.shape[1] // 2 * 2
        p = p[:h, :w].reshape(h // 2, 2, w // 2, 2).mean(axis=(1, 3))
        if p.shape != (ms.height, ms.width):
            sys.exit(f"pan at 1 m is {p.shape}, ms {ms.height}x{ms.width}")
        gsd = ms.transform.a
        print(f"{PAN.name} averaged 2x2 against {MS.name} ({ms.width}x{ms.height} px at {gsd:g} m)")
        print("| band | content east (m) | content south (m) | `[camera] offset_m` |")
        print("|---|---|---|---|")
        for b, name in BANDS.items():
            dx, dy = shift(zscore(p), zscore(ms.read(b)))
            e, s = dx * gsd, dy * gsd
            print(f"| {b} ({name}) | {e:+.2f} | {s:+.2f} | [{e:.2f}, {-s:.2f}] |")


if __name__ == "__main__":
    main()
