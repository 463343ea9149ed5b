#!/usr/bin/env python3
"""terranav against OpenCV matchTemplate on the same frames (run by vs_opencv.sh).

Per map, in one run:

1. Writes a route CSV (local metres: x east, y north, origin at the map
   centre; docs/data.md) whose checkpoints every SPACING metres fall on a
   7 x 7 grid plus one (K = 50), and builds a base along it with
   `terranav base build`; checks K, the first and last checkpoint and the
   frame size against `terranav base info`.
2. Cuts frames north-up from the map with numpy/OpenCV (bilinear, at the
   base's GSD and frame size) at known positions: a checkpoint plus a
   uniform random shift within +-20 % of the footprint on each axis; writes
   them as 16-bit PNG and a poses CSV (heading 0, the base's altitude, the
   true x_m, y_m).
3. OpenCV: cuts its own reference at every checkpoint — the ground the
   base's references cover (the working area plus the +-R offset search:
   BaseParams::reference_px, from the base's configuration) at the base GSD
   — and for every frame runs cv2.matchTemplate(TM_CCOEFF_NORMED) of the
   frame's central 70 % (the base's working area) against each of the K
   references, cv2.setNumThreads(1); times only the matchTemplate calls and
   the argmax; top-1 = the best-scoring checkpoint is the frame's.
4. terranav: `terranav locate BASE --frames DIR --poses CSV --csv OUT
   --single-thread` (RAYON_NUM_THREADS=1); reads time_ms (localisation
   alone: query preparation, six methods with the offset search, metric
   fix) and the recognised seq; twice: with the pose search at the
   default sigma (target ratio <= 0.4) and with the reported heading and
   altitude trusted, `--heading-sigma-deg 0 --altitude-sigma 0` (target
   <= 0.2, the issue's 1/5).
   Steps 3 (8-bit) and 4 run --rounds times (default 3), each round in
   chunks of --chunk frames (default 10) in turn: OpenCV on a chunk, then
   terranav on it (one `locate` run per chunk and mode). On a shared
   machine the speed drifts over seconds, so each chunk's ratio (median
   terranav time over median OpenCV time of its frames) is of runs made a
   fraction of a second apart.
5. Prints a markdown table per map, one row per terranav run: the median
   of the rounds' per-frame medians, and the median of every chunk's ratio
   with the range of the rounds' (each the median of its chunks'); accuracy
   over the first round's frames (the runs are deterministic). Each map draws its frames from its own random stream
   (seed, map), so they do not depend on the other maps listed.

Georeference of the cuts (the maps are north-up): map pixel (col, row) of a
local point (x, y) is ((W-1)/2 + x/gsd_x, (H-1)/2 - y/gsd_y), integer
values at pixel centres as in terranav::io::map. gsd from data/aerial's
README and the GeoTIFF tags: Atlanta 0.5 m (UTM metres; the point scale
factor, ~1.0003 here, is ignored: <= 6 cm over the area used), Las Vegas
2.7e-6 deg at latitude 36.1406 deg with the WGS-84 radii of curvature
(0.2432 m E-W x 0.2998 m N-S); the coarse Landsat 7 map as a plain
PNG at 23.7 m/px (MAPS["landsat"] says why), the same for both sides.
terranav's median error_m checks it.
"""

import argparse
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

WGS84_A = 6_378_137.0
WGS84_F = 1.0 / 298.257_223_563


def wgs84_gsd(deg_per_px, lat_deg):
    """Metres per pixel (east, north) of a geographic raster at lat_deg."""
    e2 = WGS84_F * (2.0 - WGS84_F)
    s = math.sin(math.radians(lat_deg))
    m = WGS84_A * (1.0 - e2) / (1.0 - e2 * s * s) ** 1.5
    n = WGS84_A / math.sqrt(1.0 - e2 * s * s)
    rad = math.radians(deg_per_px)
    return rad * n * math.cos(math.radians(lat_deg)), rad * m


MAPS = {
    "atlanta": {
        "path": "data/aerial/spacenet_atlanta_pan_0.5m.tif",
        "gsd_m": (0.5, 0.5),
        "altitude_m": 50.0,
        "spacing_m": 40.0,
    },
    "vegas": {
        "path": "data/aerial/spacenet_vegas_pan_0.3m.tif",
        "gsd_m": wgs84_gsd(2.7e-6, 36.1406),
        # 2 * 64 * tan 30 deg = 73.9 m: 304 map pixels E-W (246 N-S).
        "altitude_m": 64.0,
        "spacing_m": 34.0,
    },
    "landsat": {
        # A coarse map: the false-colour composite (NIR, red, green), 30 m
        # Web Mercator pixels, about 23.7 m on the ground. Its GeoTIFF marks
        # value 0 nodata, which the reservoirs of the hills are in all three
        # bands, and a base refuses any footprint holding nodata; so both
        # sides read the luma of its three bands written as a plain PNG at
        # 23.7 m/px (`base build --gsd-m`), the reservoirs as black ground.
        # Footprint 2 * 1500 * tan 30 deg = 1732 m: 73 px frames. The grid
        # is centred on the hills east of the bay (the map centre is the
        # bay): the 7 x 7 placement with the least open water (0.15 % of the
        # reference footprints black in near-infrared).
        "path": "data/aerial/landsat7_sfbay_30m.tif",
        "png_gsd_m": 23.7,
        "gsd_m": (23.7, 23.7),
        "altitude_m": 1500.0,
        "spacing_m": 1200.0,
        "centre_m": (13250.0, 5500.0),
    },
}

ROWS, COLS = 7, 7  # checkpoint grid; plus one step north: K = 50


def grid_checkpoints(spacing, centre=(0.0, 0.0)):
    """The checkpoints in route order: a serpentine over a ROWS x COLS grid
    (rows west-east, then east-west, ...) centred on `centre` (local
    metres; the map centre by default), then one step
    north. Each leg is a whole number of spacings, so terranav's
    checkpoints every `spacing` along the route are exactly these points."""
    pts = []
    y0 = centre[1] - (ROWS / 2.0) * spacing
    x0 = centre[0] - ((COLS - 1) / 2.0) * spacing
    for r in range(ROWS):
        cols = range(COLS) if r % 2 == 0 else range(COLS - 1, -1, -1)
        for c in cols:
            pts.append((x0 + c * spacing, y0 + r * spacing))
    last = pts[-1]
    pts.append((last[0], last[1] + spacing))
    return pts


def write_route(path, pts, altitude):
    """The route's waypoints: the corners of the serpentine and its end."""
    way = [pts[0]]
    for i in range(1, len(pts) - 1):
        (ax, ay), (bx, by), (cx, cy) = pts[i - 1], pts[i], pts[i + 1]
        if (bx - ax, by - ay) != (cx - bx, cy - by):
            way.append(pts[i])
    way.append(pts[-1])
    with open(path, "w") as f:
        f.write("# written by scripts/bench/vs_opencv.py\nx_m,y_m,z_m\n")
        for x, y in way:
            f.write(f"{x:.3f},{y:.3f},{altitude}\n")


def run(cmd, **kw):
    """Runs a command; on failure exits with its stderr, not a traceback."""
    done = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if done.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))}: exit {done.returncode}\n{done.stderr.strip()}")
    return done


def base_info(bin_, base):
    """K, first/last checkpoint positions and the base's configuration, from
    `terranav base info` (not from the base file)."""
    out = run([bin_, "base", "info", str(base)]).stdout
    info = {}
    for line in out.splitlines():
        if line.startswith("checkpoints") and line.split()[1].isdigit():
            info["k"] = int(line.split()[1])
        elif line.strip().startswith("first"):
            # "  first     #0 at (x, y) m, last #49 at (x, y) m"
            parts = line.replace("(", " ").replace(")", " ").replace(",", " ").split()
            info["first"] = (float(parts[3]), float(parts[4]))
            info["last"] = (float(parts[9]), float(parts[10]))
        elif line.startswith("config"):
            info["config"] = json.loads(line[len("config"):].strip())
    return info


def reference_px(cfg):
    """BaseParams::reference_px of the base's configuration: the side of the
    ground the base's references cover (working area + the +-R search)."""
    n = cfg["signal"]["size"]
    frac = cfg["signal"]["working_area"]["fraction"]
    side = min(cfg["frame_width_px"], cfg["frame_height_px"])
    gsd = cfg["signal"]["gsd_m"]
    footprint = side * gsd
    window_pixel_m = frac * side * gsd / n
    r = max(math.ceil(cfg["search_fraction"] * footprint / window_pixel_m - 1e-9), 0)
    return round((n + 2 * r) * window_pixel_m / gsd)


class MapCutter:
    """North-up bilinear cuts of a north-up map in terranav's local frame."""

    def __init__(self, path, gsd_m):
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # GeoTIFF tags
        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
        if img is None:
            sys.exit(f"cannot read {path}")
        if img.ndim == 3:
            img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        self.img = img.astype(np.float32)
        self.h, self.w = self.img.shape
        self.gx, self.gy = gsd_m
        self.lo, self.hi = np.percentile(self.img, [0.1, 99.9])

    def to_u8(self, cut):
        """A cut as 8-bit, with the map's stretch."""
        scaled = (cut - self.lo) * (255.0 / max(self.hi - self.lo, 1e-9))
        return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)

    def cut(self, x_m, y_m, side_px, gsd):
        """side_px x side_px pixels of gsd metres centred on (x_m, y_m)."""
        k = (np.arange(side_px, dtype=np.float64) - (side_px - 1) / 2.0) * gsd
        cols = (self.w - 1) / 2.0 + (x_m + k) / self.gx
        rows = (self.h - 1) / 2.0 - (y_m - k) / self.gy
        if cols.min() < 0 or rows.min() < 0 or cols.max() > self.w - 1 or rows.max() > self.h - 1:
            sys.exit(f"cut at ({x_m:.1f}, {y_m:.1f}) m leaves the map")
        mx, my = np.meshgrid(cols.astype(np.float32), rows.astype(np.float32))
        return cv2.remap(self.img, mx, my, cv2.INTER_LINEAR)


def match_all(refs, templates, seqs):
    """Per template: ms of matchTemplate against every reference plus the
    argmax; and how many templates score best at their own checkpoint."""
    cv2.matchTemplate(refs[0], templates[0], cv2.TM_CCOEFF_NORMED)  # warm-up
    times, top1 = [], 0
    for tmpl, seq in zip(templates, seqs):
        best, best_i = -np.inf, -1
        start = time.perf_counter()
        for i, ref in enumerate(refs):
            res = cv2.matchTemplate(ref, tmpl, cv2.TM_CCOEFF_NORMED)
            _, score, _, _ = cv2.minMaxLoc(res)
            if score > best:
                best, best_i = score, i
        times.append((time.perf_counter() - start) * 1e3)
        top1 += best_i == seq
    return times, top1


def bench_map(name, spec, args, rng):
    work = Path(args.out) / name
    frames_dir = work / "frames"
    frames_dir.mkdir(parents=True, exist_ok=True)
    for old in frames_dir.iterdir():
        old.unlink()
    pts = grid_checkpoints(spec["spacing_m"], spec.get("centre_m", (0.0, 0.0)))
    route = work / "route.csv"
    write_route(route, pts, spec["altitude_m"])
    base = work / "base.tnav"
    map_path, gsd_args = spec["path"], []
    if "png_gsd_m" in spec:
        img = cv2.imread(spec["path"], cv2.IMREAD_COLOR)
        if img is None:
            sys.exit(f"cannot read {spec['path']}")
        map_path = str(work / "map.png")
        cv2.imwrite(map_path, cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
        gsd_args = ["--gsd-m", str(spec["png_gsd_m"])]
    print(f"{name}: building the base ...", file=sys.stderr)
    built = run([args.bin, "base", "build", "--map", map_path, *gsd_args, "--route", str(route),
                 "--spacing-m", str(spec["spacing_m"]), "--altitude-m", str(spec["altitude_m"]),
                 "--out", str(base)]).stdout.strip()
    print(f"  {built}", file=sys.stderr)
    info = base_info(args.bin, base)
    cfg = info["config"]
    k = info["k"]
    if k != len(pts):
        sys.exit(f"{name}: the base has {k} checkpoints, the route was made for {len(pts)}")
    for got, want in ((info["first"], pts[0]), (info["last"], pts[-1])):
        if max(abs(got[0] - want[0]), abs(got[1] - want[1])) > 0.05:
            sys.exit(f"{name}: base info puts a checkpoint at {got}, expected {want}")
    fw, fh = cfg["frame_width_px"], cfg["frame_height_px"]
    gsd = cfg["signal"]["gsd_m"]
    footprint = min(fw, fh) * gsd
    ref_px = reference_px(cfg)
    tmpl_px = max(round(cfg["signal"]["working_area"]["fraction"] * min(fw, fh)), 1)
    cutter = MapCutter(map_path, spec["gsd_m"])

    # Frames near the checkpoints, north-up, with their poses.
    n_frames = args.quick_frames if args.quick else k * args.frames_per_checkpoint
    truth = []
    poses = [["image", "heading_deg", "altitude_m", "x_m", "y_m"]]
    for i in range(n_frames):
        cp = i % k
        dx, dy = rng.uniform(-0.2, 0.2, size=2) * footprint
        x, y = pts[cp][0] + dx, pts[cp][1] + dy
        frame = cutter.cut(x, y, fw, gsd) if fw == fh else None
        if frame is None:
            sys.exit("non-square frames are not cut by this script")
        fname = f"frame_{i:04d}.png"
        cv2.imwrite(str(frames_dir / fname), np.clip(np.rint(frame), 0, 65535).astype(np.uint16))
        truth.append({"image": fname, "seq": cp, "x": x, "y": y, "frame": frame})
        poses.append([f"frames/{fname}", "0", str(spec["altitude_m"]), f"{x:.4f}", f"{y:.4f}"])
    poses_csv = work / "poses.csv"
    with open(poses_csv, "w", newline="") as f:
        csv.writer(f).writerows(poses)

    # OpenCV: its references at the checkpoints, then every frame against
    # all; on 8-bit images (its fast path; the map's 0.1-99.9 % range
    # stretched to 0..255, so only quantisation differs from terranav's
    # input) and, for reference, on the float32 cuts.
    refs = [cutter.cut(x, y, ref_px, gsd) for (x, y) in pts]
    lo = (fw - tmpl_px) // 2
    templates = [np.ascontiguousarray(t["frame"][lo:lo + tmpl_px, lo:lo + tmpl_px]) for t in truth]
    seqs = [t["seq"] for t in truth]
    refs_u8, templates_u8 = [cutter.to_u8(r) for r in refs], [cutter.to_u8(t) for t in templates]
    cv_f32_ms, cv_f32_top1 = match_all(refs, templates, seqs)

    # Rounds, each chunk by chunk: OpenCV (8-bit) on a chunk's frames, then
    # terranav on the same frames with its pose search and without. The
    # machine's speed drifts over seconds on a shared host, so each chunk's
    # ratio compares runs made a fraction of a second apart; a round's
    # ratio is the median of its chunks', the table's the median of all.
    chunks = chunk_dirs(work, truth, poses, args.chunk)
    rounds = []
    for _ in range(args.rounds):
        cv_ms, cv_top1, ratios = [], 0, [[] for _ in MODES]
        modes = [{"label": label, "target": target, "tn_ms": [], "tn_top1": 0, "accepted": 0,
                  "failed": 0, "errors": [], "wall_s": 0.0}
                 for label, _, target, _ in MODES]
        for members, chunk in chunks:
            ms, top1 = match_all(refs_u8, [templates_u8[i] for i in members],
                                 [seqs[i] for i in members])
            cv_ms += ms
            cv_top1 += top1
            for j, (_, extra, _, csv_name) in enumerate(MODES):
                out_csv = chunk / csv_name
                env = dict(os.environ, RAYON_NUM_THREADS="1")
                start = time.perf_counter()
                run([args.bin, "locate", str(base), "--frames", str(chunk / "frames"), "--poses",
                     str(chunk / "poses.csv"), "--csv", str(out_csv), "--single-thread", *extra],
                    env=env)
                m = modes[j]
                m["wall_s"] += time.perf_counter() - start
                with open(out_csv, newline="") as f:
                    by_name = {Path(r["image"]).name: r for r in csv.DictReader(f)}
                tn = []
                for i in members:
                    t = truth[i]
                    r = by_name[t["image"]]
                    if r["status"] != "ok":
                        m["failed"] += 1
                        continue
                    tn.append(float(r["time_ms"]))
                    m["tn_top1"] += int(r["seq"]) == t["seq"]
                    m["accepted"] += r["accepted"] == "true"
                    m["errors"].append(float(r["error_m"]))
                m["tn_ms"] += tn
                if tn:
                    ratios[j].append(statistics.median(tn) / statistics.median(ms))
        for m, r in zip(modes, ratios):
            m["chunk_ratios"] = r
        rounds.append({"cv_ms": cv_ms, "cv_top1": cv_top1, "modes": modes})
    return {
        "name": name, "k": k, "frames": n_frames, "frame_px": f"{fw}×{fh}",
        "ref_px": ref_px, "tmpl_px": tmpl_px, "gsd": gsd,
        "cv_f32_ms": cv_f32_ms, "cv_f32_top1": cv_f32_top1, "rounds": rounds,
        "chunk": args.chunk,
    }


def chunk_dirs(work, truth, poses, size):
    """The frames in chunks of `size`, each a folder of hard links to the
    frames with its own poses CSV (the rows of `poses` for its frames):
    [(frame indices, folder)]."""
    root = work / "chunks"
    shutil.rmtree(root, ignore_errors=True)
    out = []
    for c, lo in enumerate(range(0, len(truth), size)):
        members = list(range(lo, min(lo + size, len(truth))))
        d = root / f"c{c:03d}"
        (d / "frames").mkdir(parents=True)
        for i in members:
            name = truth[i]["image"]
            os.link(work / "frames" / name, d / "frames" / name)
        with open(d / "poses.csv", "w", newline="") as f:
            csv.writer(f).writerows([poses[0]] + [poses[i + 1] for i in members])
        out.append((members, d))
    return out


def table(r):
    n = r["frames"]
    rounds = r["rounds"]
    med = statistics.median
    cv_meds = [med(x["cv_ms"]) for x in rounds]
    cv_f32 = med(r["cv_f32_ms"])
    pct = lambda c: f"{c}/{n} ({100.0 * c / n:.0f} %)"
    span = lambda v, f: f"{f(min(v))}–{f(max(v))}" if len(v) > 1 else f(v[0])
    ms = lambda v: f"{v:.1f}"
    lines = [
        f"**{r['name']}**: frames {r['frame_px']} px at {r['gsd']:.3f} m/px; "
        f"OpenCV template {r['tmpl_px']} px (central 70 %) in references of {r['ref_px']} px; "
        f"{len(rounds)} rounds; OpenCV {med(cv_meds):.1f} ms/frame (rounds' medians "
        f"{span(cv_meds, ms)}), top-1 {pct(rounds[0]['cv_top1'])}",
        "",
        "| K | frames | terranav | terranav ms/frame (rounds' medians) "
        "| ratio terranav/OpenCV (median of the chunks; rounds' range) | target | terranav top-1 "
        "| terranav accepted | median error_m |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for j, first in enumerate(rounds[0]["modes"]):
        tn = [med(x["modes"][j]["tn_ms"]) if x["modes"][j]["tn_ms"] else float("nan")
              for x in rounds]
        # Per round the median of its chunks' ratios; overall the median of
        # every chunk's.
        ratios = [med(x["modes"][j]["chunk_ratios"]) for x in rounds]
        ratio = med([v for x in rounds for v in x["modes"][j]["chunk_ratios"]])
        err = med(first["errors"]) if first["errors"] else float("nan")
        verdict = "met" if ratio <= first["target"] else "not met"
        lines.append(
            f"| {r['k']} | {n} | {first['label']} | {med(tn):.1f} ({span(tn, ms)}) "
            f"| {ratio:.2f} ({span(ratios, lambda v: f'{v:.2f}')}) "
            f"| ≤ {first['target']} ({verdict}) "
            f"| {pct(first['tn_top1'])} | {pct(first['accepted'])} | {err:.2f} |")
    first = rounds[0]["modes"][0]
    failed = sum(m["failed"] for x in rounds for m in x["modes"])
    lines += [
        "",
        f"{failed} frames failed. OpenCV on the float32 cuts "
        f"instead of 8-bit: {cv_f32:.1f} ms/frame median, top-1 {pct(r['cv_f32_top1'])}. "
        f"The whole `locate` run with the pose search (base opened once, {n} frames decoded "
        f"and located) took {first['wall_s']:.2f} s wall (first round, in chunks of "
        f"{r['chunk']} frames, each run opening the base).",
    ]
    return "\n".join(lines)


# terranav's runs: (label, extra `locate` flags, target ratio to OpenCV's
# median, CSV). The budget: <= 1/5 of OpenCV's time with the
# reported pose trusted, at most twice that with the pose search on.
MODES = [
    ("pose search (default σ)", [], 0.4, "terranav.csv"),
    ("pose trusted (σ = 0)", ["--heading-sigma-deg", "0", "--altitude-sigma", "0"], 0.2,
     "terranav_pose_trusted.csv"),
]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--bin", required=True, help="the terranav binary")
    p.add_argument("--out", required=True, help="work folder")
    p.add_argument("--quick", action="store_true", help="5 frames on one map (Atlanta)")
    p.add_argument("--quick-frames", type=int, default=5, help=argparse.SUPPRESS)
    p.add_argument("--frames-per-checkpoint", type=int, default=2)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--chunk", type=int, default=10,
                   help="frames per turn of OpenCV and terranav within a round (default 10)")
    p.add_argument("--rounds", type=int, default=3,
                   help="OpenCV then terranav, this many times (default 3)")
    p.add_argument("--maps", default="atlanta,vegas,landsat",
                   help="comma-separated: atlanta, vegas, landsat")
    args = p.parse_args()
    sys.stdout.reconfigure(line_buffering=True)
    cv2.setNumThreads(1)
    if args.chunk < 1:
        sys.exit(f"--chunk {args.chunk}: must be at least 1")
    if args.rounds < 1:
        sys.exit(f"--rounds {args.rounds}: must be at least 1")
    names = ["atlanta"] if args.quick else args.maps.split(",")
    commit = run(["git", "rev-parse", "--short", "HEAD"]).stdout.strip()
    print(f"commit {commit}; OpenCV {cv2.__version__} (threads {cv2.getNumThreads()}), "
          f"numpy {np.__version__}; seed {args.seed}; load average at the start "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print()
    for name in names:
        if name not in MAPS:
            sys.exit(f"unknown map {name!r} ({', '.join(MAPS)})")
        # Each map's own stream: its frames do not depend on the others listed.
        rng = np.random.default_rng([args.seed, list(MAPS).index(name)])
        print(table(bench_map(name, MAPS[name], args, rng)))
        print()
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
