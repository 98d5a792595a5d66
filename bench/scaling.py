#!/usr/bin/python3
"""How elements, links and time grow with the number of input polygons and with the threshold.

    bench/scaling.py [--hrad build/hrad] [--repeat 3]

Scene: the shadow scene's light and occluder over an 8 x 8 floor given as n x n input quads
(n = 1, 10, 32: 1, 100 and 1024 polygons), optionally with four large dim walls far away (40 x 10
each, 20 m out, facing the centre: much area, little light). The lit geometry is the same in every
variant, so an ideal solver's element and link counts do not depend on how the floor is split.
Each configuration is solved `repeat` times; time is the minimum of the solver's solve_total.
Writes bench/results/scaling.csv.
"""
import argparse
import csv
import json
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def write_scene(path, n, dim_walls):
    v, f = [], []

    def quad(mat, pts):
        base = len(v)
        v.extend(pts)
        f.append((mat, [base + 1, base + 2, base + 3, base + 4]))

    quad("light", [(-0.5, 3, -0.5), (0.5, 3, -0.5), (0.5, 3, 0.5), (-0.5, 3, 0.5)])
    quad("black", [(-0.5, 1.5, -0.5), (-0.5, 1.5, 0.5), (0.5, 1.5, 0.5), (0.5, 1.5, -0.5)])
    quad("black", [(-0.5, 1.5, -0.5), (0.5, 1.5, -0.5), (0.5, 1.5, 0.5), (-0.5, 1.5, 0.5)])
    s = 8.0 / n
    for i in range(n):
        for j in range(n):
            x0, z0 = -4 + i * s, -4 + j * s
            quad("floor", [(x0, 0, z0), (x0, 0, z0 + s), (x0 + s, 0, z0 + s), (x0 + s, 0, z0)])
    if dim_walls:
        d, w, h = 20.0, 20.0, 10.0
        quad("floor", [(-w, 0, -d), (w, 0, -d), (w, h, -d), (-w, h, -d)])  # faces +z
        quad("floor", [(-w, 0, d), (-w, h, d), (w, h, d), (w, 0, d)])  # faces -z
        quad("floor", [(-d, 0, -w), (-d, h, -w), (-d, h, w), (-d, 0, w)])  # faces +x
        quad("floor", [(d, 0, -w), (d, 0, w), (d, h, w), (d, h, -w)])  # faces -x
    mtl = path[:-4] + ".mtl"
    with open(mtl, "w") as m:
        m.write("newmtl light\nKd 0 0 0\nKe 10 10 10\nnewmtl black\nKd 0 0 0\n"
                "newmtl floor\nKd 0.5 0.5 0.5\n")
    with open(path, "w") as o:
        o.write("mtllib %s\n" % os.path.basename(mtl))
        for p in v:
            o.write("v %g %g %g\n" % p)
        cur = None
        for mat, idx in f:
            if mat != cur:
                o.write("usemtl %s\n" % mat)
                cur = mat
            o.write("f %s\n" % " ".join(map(str, idx)))
    return len(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="hrad-scaling-")
    rows = []
    for dim in (False, True):
        for n in (1, 10, 32):
            path = os.path.join(tmp, "floor_%d_%d.obj" % (n, dim))
            polys = write_scene(path, n, dim)
            for eps in (1e-3, 2e-4, 5e-5):
                st = os.path.join(tmp, "st.json")
                best = None
                for _ in range(args.repeat):
                    subprocess.run([args.hrad, "solve", path, "-q", "--eps", "%g" % eps,
                                    "--stats", st], check=True)
                    j = json.load(open(st))
                    if best is None or j["time_seconds"]["solve_total"] < best["time_seconds"]["solve_total"]:
                        best = j
                row = dict(floor_quads=n * n, dim_walls=int(dim), input_polygons=polys, eps=eps,
                           patches=best["counts"]["patches"], elements=best["counts"]["elements"],
                           leaves=best["counts"]["leaves"], links=best["counts"]["links"],
                           rays=best["rays"], link_estimates=best["link_estimates"],
                           solve_s=round(best["time_seconds"]["solve_total"], 4),
                           peak_rss_mb=round(best["memory_bytes"]["peak_rss"] / 1e6, 1))
                rows.append(row)
                print(",".join(str(x) for x in row.values()), flush=True)
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "scaling.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
