#!/usr/bin/env python3
"""Co-registered image pairs for recognition under a change of appearance
(issue 11): single-band GeoTIFFs cut from the bundled multispectral images,
same georeference as their source, and a lawnmower route over each.

Writes into OUT:
- landsat_grey.tif   BT.601 luma of the three bands of landsat7_sfbay_30m.tif
                     (a false-colour composite: near-infrared, red, green) —
                     what terranav reads from the composite as a map;
- landsat_vis.tif    the visible grey: the mean of the red and green bands;
- landsat_nir.tif, landsat_red.tif, landsat_green.tif  one band each;
  (uint8, nodata 0 where the composite is 0 in all three bands);
- rotterdam_pan.tif  spacenet_rotterdam_pan_0.5m.tif as it is (uint16);
- rotterdam_{blue,green,red,nir}.tif  the four bands of
                     spacenet_rotterdam_ms4_1m.tif (float32; band order as
                     stored: WorldView-2 blue, green, red, near-infrared —
                     "a 3,2,1 composite looks like natural colour");
- rotterdam_msgrey.tif  BT.601 luma of its red, green and blue bands: the
                     visible grey of the same sensor, for frames in one
                     visible band against a visible-grey reference;
- landsat_route.csv  a route through the valid part of the Landsat scene
  (Landsat 7's scan-line-corrector gaps are nodata stripes): a depth-first
  walk over a grid of SPACING m whose every step is one grid step, so that
  `base build --spacing-m SPACING --min-separation-m 0.9·SPACING` puts a
  checkpoint on each grid point visited, once, and only on points whose
  2 footprints × 2 footprints square holds no nodata and at most 10 % open
  water (near-infrared 0: water is black and featureless in that band, so
  no matcher can place a frame over it; a route planner keeps checkpoints
  on land);
- rotterdam_route.csv  a lawnmower inside the Rotterdam square.
Routes are in terranav's local metres (origin at the map centre).

Usage: make_pairs.py DATA_DIR OUT (the venv of scripts/test.sh has rasterio).
"""

import os
import sys

import numpy as np
import rasterio


def write(path, arr, profile, nodata=None):
    p = dict(profile)
    p.update(count=1, dtype=arr.dtype.name, compress="deflate", tiled=False)
    p.pop("blockxsize", None)
    p.pop("blockysize", None)
    p["nodata"] = nodata
    tmp = path + ".tmp"
    with rasterio.open(tmp, "w", **p) as dst:
        dst.write(arr, 1)
    os.replace(tmp, path)


def route(path, half_w, half_h, legs, z):
    """A lawnmower of `legs` east-west legs inside ±half_w × ±half_h."""
    ys = np.linspace(-half_h, half_h, legs)
    rows = []
    for i, y in enumerate(ys):
        xs = (-half_w, half_w) if i % 2 == 0 else (half_w, -half_w)
        rows += [(xs[0], y), (xs[1], y)]
    with open(path, "w") as f:
        f.write("x_m,y_m,z_m\n")
        for x, y in rows:
            f.write(f"{x:.1f},{y:.1f},{z}\n")


def landsat_route(path, src, valid, water, spacing_m, altitude_m, hfov_deg=60.0):
    """The depth-first grid walk of the module doc."""
    from rasterio.warp import transform

    h, w = valid.shape
    sx, sy = src.transform.a, -src.transform.e
    cx, cy = src.transform * ((w - 1) / 2 + 0.5, (h - 1) / 2 + 0.5)
    lon, lat = transform(src.crs, "EPSG:4326", [cx], [cy])
    k = 1.0 / np.cos(np.radians(lat[0]))  # Mercator scale: CRS metres per metre
    footprint = 2 * altitude_m * np.tan(np.radians(hfov_deg / 2))
    half_px = int(np.ceil(footprint * k / sx))  # half of 2 footprints
    integral = np.pad((~valid).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    wet = np.pad(water.cumsum(0).cumsum(1), ((1, 0), (1, 0)))

    def ok(x_m, y_m):
        col = (w - 1) / 2 + x_m * k / sx
        row = (h - 1) / 2 - y_m * k / sy
        c0, r0 = int(col) - half_px, int(row) - half_px
        c1, r1 = int(col) + half_px + 1, int(row) + half_px + 1
        if c0 < 0 or r0 < 0 or c1 > w or r1 > h:
            return False
        box = lambda t: t[r1, c1] - t[r0, c1] - t[r1, c0] + t[r0, c0]
        return box(integral) == 0 and box(wet) <= 0.1 * (r1 - r0) * (c1 - c0)

    n_x = int((w * sx / k) / 2 // spacing_m)
    n_y = int((h * sy / k) / 2 // spacing_m)
    good = {(i, j) for i in range(-n_x, n_x + 1) for j in range(-n_y, n_y + 1)
            if ok(i * spacing_m, j * spacing_m)}
    # The largest 4-connected component, walked depth first (back steps
    # included: each step is one grid step, revisits removed by the base's
    # minimum separation).
    seen, best = set(), []
    for start in sorted(good):
        if start in seen:
            continue
        comp, stack = [], [start]
        seen.add(start)
        while stack:
            p = stack.pop()
            comp.append(p)
            for d in ((1, 0), (0, -1), (-1, 0), (0, 1)):
                q = (p[0] + d[0], p[1] + d[1])
                if q in good and q not in seen:
                    seen.add(q)
                    stack.append(q)
        if len(comp) > len(best):
            best = comp
    comp = set(best)
    start = max(comp, key=lambda p: (p[1], -p[0]))  # north-west-most
    walk, visited = [start], {start}

    def dfs(p):
        for d in ((1, 0), (0, -1), (-1, 0), (0, 1)):
            q = (p[0] + d[0], p[1] + d[1])
            if q in comp and q not in visited:
                visited.add(q)
                walk.append(q)
                dfs(q)
                walk.append(p)

    sys.setrecursionlimit(100000)
    dfs(start)
    while len(walk) > 1 and walk[-1] in walk[:-1]:
        walk.pop()  # no trailing back steps
    with open(path, "w") as f:
        f.write("x_m,y_m,z_m\n")
        for i, j in walk:
            f.write(f"{i * spacing_m:.1f},{j * spacing_m:.1f},{altitude_m}\n")
    return len(comp)


def main():
    data, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    with rasterio.open(os.path.join(data, "landsat7_sfbay_30m.tif")) as src:
        a = src.read().astype(np.float64)  # (3, H, W): NIR, red, green
        prof = src.profile
    valid = (a > 0).any(axis=0)
    u8 = lambda v: np.where(valid, np.clip(np.rint(v), 1, 255), 0).astype(np.uint8)
    write(os.path.join(out, "landsat_grey.tif"), u8(0.299 * a[0] + 0.587 * a[1] + 0.114 * a[2]), prof, 0)
    write(os.path.join(out, "landsat_vis.tif"), u8((a[1] + a[2]) / 2), prof, 0)
    for name, b in (("nir", 0), ("red", 1), ("green", 2)):
        write(os.path.join(out, f"landsat_{name}.tif"), u8(a[b]), prof, 0)
    with rasterio.open(os.path.join(data, "spacenet_rotterdam_pan_0.5m.tif")) as src:
        write(os.path.join(out, "rotterdam_pan.tif"), src.read(1), src.profile)
    with rasterio.open(os.path.join(data, "spacenet_rotterdam_ms4_1m.tif")) as src:
        ms = src.read().astype(np.float32)
        prof = src.profile
    for name, b in (("blue", 0), ("green", 1), ("red", 2), ("nir", 3)):
        write(os.path.join(out, f"rotterdam_{name}.tif"), ms[b], prof)
    luma = 0.299 * ms[2] + 0.587 * ms[1] + 0.114 * ms[0]
    write(os.path.join(out, "rotterdam_msgrey.tif"), luma.astype(np.float32), prof)
    with rasterio.open(os.path.join(data, "landsat7_sfbay_30m.tif")) as src:
        n = landsat_route(
            os.path.join(out, "landsat_route.csv"), src, valid, valid & (a[0] == 0), 2000.0, 1500
        )
    print(f"landsat route: {n} grid points", file=sys.stderr)
    # Rotterdam: 300 m x 300 m.
    route(os.path.join(out, "rotterdam_route.csv"), 100.0, 100.0, 4, 30)


if __name__ == "__main__":
    main()
