#!/usr/bin/env python3
"""A synthetic orthophoto larger than memory, and a route over it.

Writes OUT.tif: a SIDE x SIDE px (default 50,000 x 50,000) 8-bit GeoTIFF,
tiled 512 x 512, DEFLATE with horizontal differencing, BigTIFF, in UTM zone
16N (EPSG:32616) at 0.5 m/px (25 km x 25 km for the default side), and
OUT_route.csv: a lawnmower route of LEGS legs of LEG_M metres (default 5 x
1.8 km plus 4 turns of 250 m: 10 km) at 50 m above the ground, in terranav's
local metres (origin at the map centre), well inside the map.

The terrain is procedural and deterministic (no random state, every pixel a
function of its global coordinates, so tiles join seamlessly): fields from
two octaves of value noise quantised into 9 grey levels (edges at the
field borders), a smooth octave of 8 px for texture inside the fields, and
a grid of darker roads every 700 px with a jittered width. It compresses to
about a tenth of its 2.5 GB raw size.

Usage: make_large_map.py OUT [--side PX] [--legs N] [--leg-m M] [--route-only]
(the venv of scripts/test.sh has rasterio and numpy:
.venv/bin/python scripts/gis/make_large_map.py /tmp/big).
"""

import argparse
import sys
import time

import numpy as np
import rasterio
from rasterio.transform import from_origin

GSD = 0.5
X0, Y0 = 700_000.0, 3_750_000.0  # UTM 16N, upper-left corner
TILE = 512
CHUNK_COLS = 8192


def hash2(ix, iy, seed):
    """A 32-bit integer hash of lattice coordinates, in [0, 1)."""
    h = (ix.astype(np.uint32) * np.uint32(0x8DA6B343)) ^ (
        iy.astype(np.uint32) * np.uint32(0xD8163841)
    )
    h ^= np.uint32(seed * 0x9E3779B1 & 0xFFFFFFFF)
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x2C1B3C6D)
    h ^= h >> np.uint32(12)
    h *= np.uint32(0x297A2D39)
    h ^= h >> np.uint32(15)
    return h.astype(np.float32) / np.float32(2**32)


def value_noise(col0, row0, width, height, cell, seed):
    """Value noise with lattice spacing `cell` px, in [0, 1): the lattice
    values (hashed) interpolated with smoothstep weights, separably (along
    the rows, then the columns), which is the same as the bilinear
    interpolation of the four lattice values around each pixel."""

    def axis(start, n):
        t = np.arange(start, start + n, dtype=np.float64) / cell
        i = np.floor(t).astype(np.int64)
        f = (t - i).astype(np.float32)
        return i, f * f * (3 - 2 * f)

    ix, fx = axis(col0, width)
    iy, fy = axis(row0, height)
    gx = np.arange(ix[0], ix[-1] + 2)
    gy = np.arange(iy[0], iy[-1] + 2)
    lattice = hash2(gx[None, :], gy[:, None], seed)
    across = lattice[:, ix - gx[0]] * (1 - fx) + lattice[:, ix - gx[0] + 1] * fx
    rows = iy - gy[0]
    return across[rows] * (1 - fy)[:, None] + across[rows + 1] * fy[:, None]


def terrain(col0, row0, width, height):
    """Grey levels (uint8) of the pixels col0.., row0.. of the map."""
    noise = lambda cell, seed: value_noise(col0, row0, width, height, cell, seed)
    fields = 0.65 * noise(96, 1) + 0.35 * noise(37, 2)
    level = np.floor(fields * 9).astype(np.float32) / 8
    texture = noise(8, 3) - 0.5
    v = 40 + 150 * level + 30 * texture
    jitter = (noise(300, 4) * 10).astype(np.int64)
    x = np.arange(col0, col0 + width, dtype=np.int64)[None, :]
    y = np.arange(row0, row0 + height, dtype=np.int64)[:, None]
    road = ((x + jitter) % 700 < 10) | ((y + jitter) % 700 < 10)
    v = np.where(road, 25 + 10 * texture, v)
    return np.clip(v, 0, 255).astype(np.uint8)


def route(side, legs, leg_m, turn_m=250.0):
    """A lawnmower route centred on the map, in local metres."""
    half = side * GSD / 2
    height = (legs - 1) * turn_m
    if leg_m / 2 + 200 > half or height / 2 + 200 > half:
        sys.exit(f"route {leg_m} m x {height} m does not fit a {side} px map")
    pts = []
    for k in range(legs):
        y = -height / 2 + k * turn_m
        xs = (-leg_m / 2, leg_m / 2) if k % 2 == 0 else (leg_m / 2, -leg_m / 2)
        pts += [(xs[0], y), (xs[1], y)]
    return pts


def write_map(path, side, profile, t0):
    """Writes the map a row of tiles at a time, in chunks of columns."""
    with rasterio.Env(GDAL_CACHEMAX=256):
        with rasterio.open(path, "w", **profile) as dst:
            for row0 in range(0, side, TILE):
                rows = min(TILE, side - row0)
                for col0 in range(0, side, CHUNK_COLS):
                    cols = min(CHUNK_COLS, side - col0)
                    dst.write(
                        terrain(col0, row0, cols, rows)[None],
                        window=rasterio.windows.Window(col0, row0, cols, rows),
                    )
                if row0 // TILE % 10 == 0:
                    done = (row0 + rows) / side
                    print(f"{100 * done:5.1f} % in {time.time() - t0:6.0f} s", file=sys.stderr)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--side", type=int, default=50_000)
    ap.add_argument("--legs", type=int, default=5)
    ap.add_argument("--leg-m", type=float, default=1800.0)
    ap.add_argument("--route-only", action="store_true", help="write only the route")
    a = ap.parse_args()
    side = a.side
    t0 = time.time()
    profile = dict(
        driver="GTiff",
        width=side,
        height=side,
        count=1,
        dtype="uint8",
        crs="EPSG:32616",
        transform=from_origin(X0, Y0, GSD, GSD),
        tiled=True,
        blockxsize=TILE,
        blockysize=TILE,
        compress="deflate",
        predictor=2,
        zlevel=6,
        BIGTIFF="YES",
    )
    if not a.route_only:
        write_map(a.out + ".tif", side, profile, t0)
    pts = route(side, a.legs, a.leg_m)
    with open(a.out + "_route.csv", "w") as f:
        f.write("# lawnmower over the synthetic map, 50 m above the ground\nx_m,y_m,z_m\n")
        for x, y in pts:
            f.write(f"{x:.1f},{y:.1f},50\n")
    length = sum(
        ((pts[i + 1][0] - pts[i][0]) ** 2 + (pts[i + 1][1] - pts[i][1]) ** 2) ** 0.5
        for i in range(len(pts) - 1)
    )
    made = "" if a.route_only else f"{a.out}.tif: {side} x {side} px in {time.time() - t0:.0f} s; "
    print(f"{made}{a.out}_route.csv: {len(pts)} waypoints, {length:.0f} m")


if __name__ == "__main__":
    main()
