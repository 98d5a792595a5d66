#!/usr/bin/python3
"""Error-vs-time sweep of `hrad solve` / `hrad probe` over eps, oracle and visibility samples.

    bench/sweep.py [--hrad build/hrad] [--repeat 3] [--quick]

For each scene and configuration: solve `repeat` times (time = minimum of the solver's own
solve_total from --stats, and of the process wall time), then probe once. Records elements, links,
rays, peak RSS (--stats JSON) and two errors:

  err_elem   area-weighted mean relative irradiance error of the leaves (element CSV):
               sum A |H_leaf - H_ref(leaf)| / sum A H_ref(leaf)
             H_ref: the closed form at the leaf centroid (shadow: floor leaves; furnace: radiosity
             B = 2 everywhere, so |B - 2| / 2), else the irradiance of the nearest leaf centroid on
             the same patch in a much finer solve (eps 4e-6, min-area 2e-7, 16 samples).
  err_probe  mean |probe - ref| / mean ref over fixed probe points (closed form for shadow and
             furnace, else `hrad probe` on the fine solve).

Writes bench/results/sweep.csv and bench/results/error_vs_time.png.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "bench", "results")
SCENES = {
    "cornell-box": os.path.join(ROOT, "scenes/cornell-box/cornell_box.obj"),
    "shadow": os.path.join(ROOT, "scenes/shadow/shadow.obj"),
    "furnace": os.path.join(ROOT, "scenes/furnace/furnace.obj"),
    "mcguire": "/work/shared/scenes-wild/cornell-box-mcguire/CornellBox-Original.obj",
}
FINE = ["--eps", "4e-6", "--min-area", "2e-7", "--visibility-samples", "16", "--tolerance", "1e-6"]


# Shadow scene closed form (scenes/shadow/README.md): light [-.5,.5]^2 at H = 3, Ke = 10.
def f_corner(a, b, h=3.0):
    A, B = a / h, b / h
    return (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A)) +
            B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B))) / (2 * math.pi)


def rect_ff(u1, u2, w1, w2):
    if u2 <= u1 or w2 <= w1:
        return 0.0
    g = lambda u, w: math.copysign(1, u) * math.copysign(1, w) * f_corner(abs(u), abs(w))
    return g(u2, w2) - g(u1, w2) - g(u2, w1) + g(u1, w1)


def shadow_irradiance(x, z):
    full = rect_ff(-0.5 - x, 0.5 - x, -0.5 - z, 0.5 - z)
    hx0, hx1 = max(-0.5, -1 - x), min(0.5, 1 - x)
    hz0, hz1 = max(-0.5, -1 - z), min(0.5, 1 - z)
    hidden = rect_ff(hx0 - x, hx1 - x, hz0 - z, hz1 - z)
    return math.pi * 10.0 * (full - hidden)


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def run(cmd):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def probe_points(name, tmp, hrad):
    """Fixed probe points per scene: a line across the shadow, the furnace centre planes, and the
    leaf centroids (every k-th) of a draft solve elsewhere."""
    pts = []
    if name == "shadow":
        pts = [(-2 + 4 * i / 80, 0, 0, 0, 1, 0) for i in range(81)]
    elif name == "furnace":
        pts = [(0.1 + 0.8 * i / 8, 0, 0.1 + 0.8 * j / 8, 0, 1, 0) for i in range(9) for j in range(9)]
    else:
        el = os.path.join(tmp, name + "_draft.csv")
        run([hrad, "solve", SCENES[name], "-q", "--quality", "draft", "--export-elements", el])
        rows = read_csv(el)
        step = max(1, len(rows) // 200)
        for r in rows[::step]:
            n = [float(r["nx"]), float(r["ny"]), float(r["nz"])]
            c = [float(r["cx"]), float(r["cy"]), float(r["cz"])]
            pts.append(tuple(c + n))
    path = os.path.join(tmp, name + "_points.csv")
    with open(path, "w") as f:
        f.write("x,y,z,nx,ny,nz\n")
        for p in pts:
            f.write(",".join("%.9g" % v for v in p) + "\n")
    return path, pts


def lum(r, prefix):
    return 0.2126 * float(r[prefix + "_r"]) + 0.7152 * float(r[prefix + "_g"]) + 0.0722 * float(r[prefix + "_b"])


class NearestLeaf:
    """Nearest fine-leaf centroid on the same patch (a uniform grid per patch)."""

    def __init__(self, rows):
        self.by_patch = {}
        for r in rows:
            c = (float(r["cx"]), float(r["cy"]), float(r["cz"]))
            self.by_patch.setdefault(r["patch"], []).append((c, lum(r, "irr")))
        self.grids = {}
        for p, items in self.by_patch.items():
            lo = [min(c[k] for c, _ in items) for k in range(3)]
            hi = [max(c[k] for c, _ in items) for k in range(3)]
            cell = max(max(h - l for l, h in zip(lo, hi)) / math.sqrt(len(items)), 1e-12)
            grid = {}
            for c, v in items:
                grid.setdefault(tuple(int((c[k] - lo[k]) / cell) for k in range(3)), []).append((c, v))
            self.grids[p] = (lo, cell, grid)

    def __call__(self, patch, c):
        lo, cell, grid = self.grids[patch]
        key = [int((c[k] - lo[k]) / cell) for k in range(3)]
        best, bv = 1e300, 0.0
        for ring in range(0, 64):
            for dx in range(-ring, ring + 1):
                for dy in range(-ring, ring + 1):
                    for dz in range(-ring, ring + 1):
                        if max(abs(dx), abs(dy), abs(dz)) != ring:
                            continue
                        for q, v in grid.get((key[0] + dx, key[1] + dy, key[2] + dz), ()):
                            d = sum((q[k] - c[k]) ** 2 for k in range(3))
                            if d < best:
                                best, bv = d, v
            if best < 1e300 and math.sqrt(best) < ring * cell:
                break
        return bv


def element_error(name, rows, fine_lookup):
    num = den = 0.0
    for r in rows:
        a = float(r["area"])
        if name == "shadow":
            if r["object"] != "floor":
                continue
            ref = shadow_irradiance(float(r["cx"]), float(r["cz"]))
            val = lum(r, "irr")
        elif name == "furnace":
            ref, val = 2.0, lum(r, "rad")
        else:
            ref = fine_lookup(r["patch"], (float(r["cx"]), float(r["cy"]), float(r["cz"])))
            val = lum(r, "irr")
        num += a * abs(val - ref)
        den += a * ref
    return num / den if den > 0 else 0.0


def probe_values(path):
    return [0.2126 * float(r["irr_r"]) + 0.7152 * float(r["irr_g"]) + 0.0722 * float(r["irr_b"])
            for r in read_csv(path)]


def configs(quick):
    eps_all = [2e-3, 1e-3, 5e-4, 2e-4, 1e-4, 5e-5, 2e-5]
    eps_few = [1e-3, 2e-4, 5e-5]
    if quick:
        eps_all, eps_few = [1e-3, 2e-4], [2e-4]
    out = [("error", e, 1e-5, 4) for e in eps_all]
    out += [("error", e, 1e-5, v) for v in (2, 8) for e in eps_few]
    out += [("bfa", e, 1e-5, 4) for e in eps_few]
    out += [("error", e, m, 4) for m in (1e-4, 1e-6) for e in eps_few]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="two configurations, for testing")
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    os.makedirs(RESULTS, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix="hrad-sweep-")
    rows_out = []
    for name in args.scenes.split(","):
        scene = SCENES[name]
        pts_path, pts = probe_points(name, tmp, args.hrad)
        fine_lookup, probe_ref = None, None
        if name == "shadow":
            probe_ref = [shadow_irradiance(p[0], p[2]) for p in pts]
        elif name == "furnace":
            probe_ref = [2.0] * len(pts)
        else:
            fel, fpr = os.path.join(tmp, name + "_fine.csv"), os.path.join(tmp, name + "_fine_probe.csv")
            run([args.hrad, "solve", scene, "-q", "--export-elements", fel] + FINE)
            run([args.hrad, "probe", scene, "-q", "--points", pts_path, "-o", fpr] + FINE)
            fine_lookup = NearestLeaf(read_csv(fel))
            probe_ref = probe_values(fpr)
        for oracle, eps, min_area, vis in configs(args.quick):
            opts = ["--oracle", oracle, "--eps", "%g" % eps, "--min-area", "%g" % min_area,
                    "--visibility-samples", str(vis)]
            el, st, pr = (os.path.join(tmp, f) for f in ("el.csv", "st.json", "pr.csv"))
            wall, solve = 1e300, 1e300
            for _ in range(args.repeat):
                w = run([args.hrad, "solve", scene, "-q", "--export-elements", el, "--stats", st] + opts)
                stats = json.load(open(st))
                wall, solve = min(wall, w), min(solve, stats["time_seconds"]["solve_total"])
            run([args.hrad, "probe", scene, "-q", "--points", pts_path, "-o", pr] + opts)
            probe = probe_values(pr)
            err_probe = sum(abs(a - b) for a, b in zip(probe, probe_ref)) / max(1e-300, sum(probe_ref))
            err_elem = element_error(name, read_csv(el), fine_lookup)
            e = stats["energy"]
            row = dict(scene=name, oracle=oracle, eps=eps, min_area=min_area, vis_samples=vis,
                       solve_s=round(solve, 4), wall_s=round(wall, 4),
                       elements=stats["counts"]["elements"], leaves=stats["counts"]["leaves"],
                       links=stats["counts"]["links"], rays=stats["rays"],
                       peak_rss_mb=round(stats["memory_bytes"]["peak_rss"] / 1e6, 1),
                       err_elem=round(err_elem, 5), err_probe=round(err_probe, 5),
                       balance_error=round(e["balance_error_fraction"], 6))
            rows_out.append(row)
            print(",".join(str(v) for v in row.values()), flush=True)
    with open(os.path.join(RESULTS, "sweep.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows_out[0].keys()))
        w.writeheader()
        w.writerows(rows_out)
    plot(rows_out, os.path.join(RESULTS, "error_vs_time.png"))


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    scenes = sorted({r["scene"] for r in rows})
    fig, axes = plt.subplots(1, len(scenes), figsize=(4.2 * len(scenes), 4), squeeze=False)
    for ax, s in zip(axes[0], scenes):
        groups = {}
        for r in rows:
            if r["scene"] != s:
                continue
            key = "%s, %d vis, min-area %g" % (r["oracle"], r["vis_samples"], r["min_area"])
            groups.setdefault(key, []).append(r)
        for key, g in sorted(groups.items()):
            g.sort(key=lambda r: r["solve_s"])
            ax.loglog([max(r["solve_s"], 1e-3) for r in g], [max(r["err_elem"], 1e-6) for r in g],
                      "o-" if key.startswith("error, 4 vis, min-area 1e-05") else ".--", label=key)
            if key.startswith("error, 4 vis, min-area 1e-05"):
                for r in g:
                    ax.annotate("%g" % r["eps"], (max(r["solve_s"], 1e-3), max(r["err_elem"], 1e-6)),
                                fontsize=6)
        ax.axhline(0.01, color="grey", lw=0.5)
        ax.set_title(s)
        ax.set_xlabel("solve time, s (min of runs)")
        ax.set_ylabel("mean relative irradiance error of leaves")
        ax.grid(True, which="both", lw=0.2)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    sys.exit(main())
