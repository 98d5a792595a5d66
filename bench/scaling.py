#!/usr/bin/python3
"""How elements, links, time and memory grow with the number of input polygons.

    bench/scaling.py [--hrad build/hrad] [--repeat 3]

Scenes:
  floor: the shadow scene's light and occluder over an 8 x 8 floor given as n x n input quads
    (n = 1, 10, 32: 1, 100 and 1024 polygons), optionally with four large dim walls far away
    (40 x 10 each, 20 m out, facing the centre: much area, little light). The lit geometry is the
    same in every variant, so an ideal solver's element and link counts do not depend on how the
    floor is split.
  room: a closed unit room whose six faces are n x n quads each (n = 4, 8, 16, 24, 40: 97 to
    9601 polygons, one wall red), lit by a 0.2 x 0.2 light facing down 5 cm below the ceiling.
    The largest is solved with clusters only (linking every pair would take about 15 GB).
Every configuration is solved with clusters (the default) and with --no-clusters, the baseline
of the same run; `repeat` times each (once for the largest room without clusters), time is the
minimum of the solver's solve_total, and the peak RSS is that of the fastest run. For the rooms,
`cluster_vs_pairwise` is sum |H_clustered - H_pairwise| A / sum H_pairwise A over the patches (the
error clustering adds). Writes bench/results/scaling.csv.
"""
import argparse
import csv
import json
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def write_obj(path, v, f, mtl_text):
    """Writes vertices v and faces f ([(material, [1-based indices])]) with their MTL; returns
    the face count."""
    mtl = path[:-4] + ".mtl"
    with open(mtl, "w") as m:
        m.write(mtl_text)
    with open(path, "w") as o:
        o.write("mtllib %s\n" % os.path.basename(mtl))
        for p in v:
            o.write("v %.9g %.9g %.9g\n" % p)
        cur = None
        for mat, idx in f:
            if mat != cur:
                o.write("usemtl %s\n" % mat)
                cur = mat
            o.write("f %s\n" % " ".join(map(str, idx)))
    return len(f)


def quads():
    """Vertex and face lists, and a function adding a quad to them."""
    v, f = [], []

    def quad(mat, pts):
        base = len(v)
        v.extend(pts)
        f.append((mat, [base + 1, base + 2, base + 3, base + 4]))

    return v, f, quad


def write_scene(path, n, dim_walls):
    v, f, quad = quads()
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
    return write_obj(path, v, f, "newmtl light\nKd 0 0 0\nKe 10 10 10\nnewmtl black\nKd 0 0 0\n"
                     "newmtl floor\nKd 0.5 0.5 0.5\n")


def room_walls(quad, n):
    """The six inward faces of the closed unit room as n x n quads each (one wall red)."""
    faces = [((0, 0, 0), (0, 0, 1), (1, 0, 0), "white"), ((0, 1, 0), (1, 0, 0), (0, 0, 1), "white"),
             ((0, 0, 0), (1, 0, 0), (0, 1, 0), "red"), ((0, 0, 1), (0, 1, 0), (1, 0, 0), "white"),
             ((0, 0, 0), (0, 1, 0), (0, 0, 1), "white"), ((1, 0, 0), (0, 0, 1), (0, 1, 0), "white")]
    for o, du, dv, mat in faces:
        for i in range(n):
            for j in range(n):
                pts = [tuple(o[k] + du[k] * a / n + dv[k] * b / n for k in range(3))
                       for a, b in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))]
                quad(mat, pts)


def write_room(path, n):
    v, f, quad = quads()
    quad("light", [(0.4, 0.95, 0.4), (0.6, 0.95, 0.4), (0.6, 0.95, 0.6), (0.4, 0.95, 0.6)])
    room_walls(quad, n)
    return write_obj(path, v, f, "newmtl light\nKd 0 0 0\nKe 10 10 10\nnewmtl white\nKd 0.7 0.7 0.7\n"
                     "newmtl red\nKd 0.7 0.1 0.1\n")


def patch_power(path):
    """sum of A * luminance(irradiance) per patch, from an element CSV"""
    out = {}
    with open(path) as f:
        for r in csv.DictReader(f):
            h = 0.2126 * float(r["irr_r"]) + 0.7152 * float(r["irr_g"]) + 0.0722 * float(r["irr_b"])
            out[r["patch"]] = out.get(r["patch"], 0.0) + float(r["area"]) * h
    return out


def solve(hrad, path, eps, clusters, repeat, tmp, elements=None):
    st = os.path.join(tmp, "st.json")
    best = None
    for _ in range(repeat):
        cmd = [hrad, "solve", path, "-q", "--eps", "%g" % eps, "--stats", st]
        if not clusters:
            cmd.append("--no-clusters")
        if elements:
            cmd += ["--export-elements", elements]
        subprocess.run(cmd, check=True)
        j = json.load(open(st))
        if best is None or j["time_seconds"]["solve_total"] < best["time_seconds"]["solve_total"]:
            best = j
    return best


def row_of(scene, size, polys, eps, clusters, j, extra):
    row = dict(scene=scene, size=size, input_polygons=polys, eps=eps, clusters=int(clusters),
               patches=j["counts"]["patches"], elements=j["counts"]["elements"],
               leaves=j["counts"]["leaves"], links=j["counts"]["links"],
               cluster_links=j["counts"]["cluster_links"], rays=j["rays"],
               link_estimates=j["link_estimates"],
               solve_s=round(j["time_seconds"]["solve_total"], 4),
               peak_rss_mb=round(j["memory_bytes"]["peak_rss"] / 1e6, 1))
    row.update(extra)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="hrad-scaling-")
    rows = []

    def emit(row):
        rows.append(row)
        print(",".join(str(x) for x in row.values()), flush=True)

    for dim in (False, True):
        for n in (1, 10, 32):
            path = os.path.join(tmp, "floor_%d_%d.obj" % (n, dim))
            polys = write_scene(path, n, dim)
            for eps in (1e-3, 2e-4, 5e-5):
                for clusters in (True, False):
                    j = solve(args.hrad, path, eps, clusters, args.repeat, tmp)
                    emit(row_of("floor+walls" if dim else "floor", n * n, polys, eps, clusters, j,
                                dict(cluster_vs_pairwise="")))
    for n in (4, 8, 16, 24, 40):
        path = os.path.join(tmp, "room_%d.obj" % n)
        polys = write_room(path, n)
        for eps in (1e-3, 5e-5):
            if n >= 40:
                jon = solve(args.hrad, path, eps, True, args.repeat, tmp)
                emit(row_of("room", n, polys, eps, True, jon, dict(cluster_vs_pairwise="")))
                continue
            on, off = os.path.join(tmp, "on.csv"), os.path.join(tmp, "off.csv")
            jon = solve(args.hrad, path, eps, True, args.repeat, tmp, on)
            joff = solve(args.hrad, path, eps, False, 1 if n >= 24 else args.repeat, tmp, off)
            a, b = patch_power(on), patch_power(off)
            diff = sum(abs(a[p] - b[p]) for p in b) / sum(b.values())
            emit(row_of("room", n, polys, eps, True, jon, dict(cluster_vs_pairwise=round(diff, 5))))
            emit(row_of("room", n, polys, eps, False, joff, dict(cluster_vs_pairwise="")))
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    with open(os.path.join(ROOT, "bench", "results", "scaling.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
