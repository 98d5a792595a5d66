#!/usr/bin/python3
"""Clusters at their worst: a closed sphere, every patch seeing every other one.

    bench/sphere.py [--hrad build/hrad] [--levels 2 3 4] [--rho 0.5]

The inside of a unit icosphere (20 * 4^level triangles facing inwards), every triangle emitting
radiance 1/pi with reflectance rho, so B = 1 / (1 - rho) on every element (a furnace). Nothing
occludes and the light is uniform, so an ideal solver's cost would not grow faster than the
polygon count; a pairwise one grows with its square. Each level is solved once with clusters
(the default); figures are given as ratios against the smallest level of the same run, with the
largest relative deviation of a leaf's radiosity from the closed form. Writes
bench/results/sphere.csv.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def write_icosphere(path, level, rho):
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
         (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]

    def unit(p):
        n = math.sqrt(sum(x * x for x in p))
        return tuple(x / n for x in p)

    v = [unit(p) for p in v]
    for _ in range(level):
        mid, nf = {}, []

        def m(a, b):
            k = (min(a, b), max(a, b))
            if k not in mid:
                v.append(unit(tuple((v[a][i] + v[b][i]) / 2 for i in range(3))))
                mid[k] = len(v) - 1
            return mid[k]

        for a, b, c in f:
            ab, bc, ca = m(a, b), m(b, c), m(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    base = os.path.splitext(path)[0]
    with open(base + ".mtl", "w") as out:
        out.write("newmtl wall\nKd %g %g %g\nKe %r %r %r\n" % (rho, rho, rho, *(3 * [1 / math.pi])))
    with open(path, "w") as out:
        out.write("mtllib %s.mtl\nusemtl wall\n" % os.path.basename(base))
        for p in v:
            out.write("v %.17g %.17g %.17g\n" % p)
        for a, b, c in f:  # reversed: the front faces the inside
            out.write("f %d %d %d\n" % (a + 1, c + 1, b + 1))
    return len(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--rho", type=float, default=0.5)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="hrad-sphere-")
    rows = []
    for level in args.levels:
        path = os.path.join(tmp, "sphere%d.obj" % level)
        n = write_icosphere(path, level, args.rho)
        st, el = os.path.join(tmp, "st.json"), os.path.join(tmp, "el.csv")
        subprocess.run([args.hrad, "solve", path, "-q", "--stats", st, "--export-elements", el],
                       check=True)
        j = json.load(open(st))
        b0 = 1.0 / (1.0 - args.rho)
        with open(el) as f:
            dev = max(abs(float(r["rad_g"]) / b0 - 1.0) for r in csv.DictReader(f))
        rows.append(dict(triangles=n, links=j["counts"]["links"],
                         cluster_links=j["counts"]["cluster_links"], rays=j["rays"],
                         solve_s=round(j["time_seconds"]["solve_total"], 3),
                         peak_rss_mb=round(j["memory_bytes"]["peak_rss"] / 1e6, 1),
                         max_deviation=float("%.3g" % dev)))
    first = rows[0]
    print("command: bench/sphere.py --levels %s --rho %g" % (" ".join(map(str, args.levels)),
                                                                args.rho))
    print("triangles   links+cluster   links/tri   solve s   x time   x triangles   peak MB   max dev")
    for r in rows:
        total = r["links"] + r["cluster_links"]
        r["time_ratio"] = round(r["solve_s"] / first["solve_s"], 2)
        print("%9d %15d %11.0f %9.3f %8.1f %13.0f %9.0f %9.1e" %
              (r["triangles"], total, total / r["triangles"], r["solve_s"], r["time_ratio"],
               r["triangles"] / first["triangles"], r["peak_rss_mb"], r["max_deviation"]))
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "sphere.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
