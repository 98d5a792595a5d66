#!/usr/bin/python3
"""A lamp facing the ceiling a small gap below it: hrad's floor and ceiling against a photon tracer.

    bench/lamp_gap.py [--hrad build/hrad] [--gap 0.001] [--photons 20000000] [--seed 1]
                      [--hrad-args "--eps 2e-4 --min-area 1e-4 --visibility-samples 4"]

The scene of tests/test_cluster.cpp ("a lamp facing the ceiling 1 mm below it"): a closed unit
room (+y up), every face white (Kd 0.7) but the red wall z = 0 (Kd 0.7 0.1 0.1); a one-sided
0.2 x 0.2 lamp (Ke 10, Kd 0) centred under the ceiling, `gap` below it and facing up. The
lamp's front absorbs all it receives (Kd 0), its back is black. All the room's light leaks out
of the gap between the lamp and the spot of ceiling it lights.

The reference traces photons from the lamp (uniform in area, cosine-distributed; at each bounce
absorbed with probability 1 - 0.7 and the survivor's RGB weight multiplied by Kd / 0.7; numpy,
seeded) and tallies the luminance of the power reaching the floor and the ceiling; it prints
each mean irradiance with its standard error (from 20 independent batches). hrad solves the same
scene, each face 8 x 8 quads as in the test, with and without clusters, at `--hrad-args`.
"""
import argparse
import csv
import os
import shlex
import subprocess
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RHO = 0.7
KE = 10.0
LUM = np.array([0.2126, 0.7152, 0.0722])


def cosine_directions(rng, axis, sign):
    """Cosine-distributed unit vectors about the axis-aligned normals (axis, sign)."""
    k = len(axis)
    u1, u2 = rng.random(k), rng.random(k)
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    a, b, c = r * np.cos(phi), np.sqrt(1.0 - u1), r * np.sin(phi)
    d = np.empty((k, 3))
    for ax in range(3):
        m = axis == ax
        o = [i for i in range(3) if i != ax]
        d[m, ax] = b[m] * sign[m]
        d[m, o[0]] = a[m]
        d[m, o[1]] = c[m]
    return d


def trace_batch(rng, n, lamp_y):
    """Luminance power reaching the floor and the ceiling, per emitted unit luminance power."""
    p = np.column_stack([0.4 + 0.2 * rng.random(n), np.full(n, lamp_y), 0.4 + 0.2 * rng.random(n)])
    d = cosine_directions(rng, np.full(n, 1), np.full(n, 1.0))
    w = np.ones((n, 3))
    floor = ceiling = 0.0
    while len(p):
        t = np.full(len(p), np.inf)
        face = np.full(len(p), -1)  # 2 * axis + (0: plane 0, 1: plane 1); 6: the lamp
        with np.errstate(divide="ignore", invalid="ignore"):
            for ax in range(3):
                for side, plane in ((0, 0.0), (1, 1.0)):
                    tt = (plane - p[:, ax]) / d[:, ax]
                    ok = (tt > 1e-12) & (tt < t)
                    t[ok] = tt[ok]
                    face[ok] = 2 * ax + side
            tt = (lamp_y - p[:, 1]) / d[:, 1]
            x, z = p[:, 0] + tt * d[:, 0], p[:, 2] + tt * d[:, 2]
            ok = (tt > 1e-12) & (tt < t) & (x >= 0.4) & (x <= 0.6) & (z >= 0.4) & (z <= 0.6)
            t[ok] = tt[ok]
            face[ok] = 6
        lum = w @ LUM
        floor += lum[face == 2].sum()
        ceiling += lum[face == 3].sum()
        live = (face != 6) & (rng.random(len(p)) < RHO)
        p = p[live] + t[live, None] * d[live]
        w = w[live]
        face = face[live]
        red = face == 4  # the wall z = 0
        w[red] *= np.array([0.7, 0.1, 0.1]) / RHO
        axis = face // 2
        sign = np.where(face % 2 == 0, 1.0, -1.0)
        d = cosine_directions(rng, axis, sign)
        p[np.arange(len(p)), axis] = np.where(face % 2 == 0, 0.0, 1.0)
    return floor / n, ceiling / n


def reference(photons, lamp_y, seed, batches=20):
    rng = np.random.default_rng(seed)
    power = np.pi * KE * 0.04  # emitted luminance power: white Ke
    per = photons // batches
    chunk = 1_000_000
    f, c = [], []
    for _ in range(batches):
        sf = sc = 0.0
        left = per
        while left:
            k = min(chunk, left)
            a, b = trace_batch(rng, k, lamp_y)
            sf, sc = sf + a * k, sc + b * k
            left -= k
        f.append(power * sf / per)
        c.append(power * sc / per)
    f, c = np.array(f), np.array(c)
    se = lambda v: v.std(ddof=1) / np.sqrt(len(v))
    return f.mean(), se(f), c.mean(), se(c)


def write_scene(workdir, lamp_y, n=8):
    mtl = os.path.join(workdir, "lamp_gap.mtl")
    obj = os.path.join(workdir, "lamp_gap.obj")
    with open(mtl, "w") as f:
        f.write("newmtl white\nKd 0.7 0.7 0.7\nnewmtl red\nKd 0.7 0.1 0.1\n"
                "newmtl light\nKd 0 0 0\nKe %g %g %g\n" % (KE, KE, KE))
    verts, faces = [], []

    def rect(mat, o, u, v):
        base = len(verts) + 1
        o, u, v = map(np.array, (o, u, v))
        verts.extend([o, o + u, o + u + v, o + v])
        faces.append((mat, "f %d %d %d %d" % (base, base + 1, base + 2, base + 3)))

    rect("light", (0.4, lamp_y, 0.4), (0, 0, 0.2), (0.2, 0, 0))
    room = [((0, 0, 0), (0, 0, 1), (1, 0, 0), "white"), ((0, 1, 0), (1, 0, 0), (0, 0, 1), "white"),
            ((0, 0, 0), (1, 0, 0), (0, 1, 0), "red"), ((0, 0, 1), (0, 1, 0), (1, 0, 0), "white"),
            ((0, 0, 0), (0, 1, 0), (0, 0, 1), "white"), ((1, 0, 0), (0, 0, 1), (0, 1, 0), "white")]
    for o, u, v, mat in room:
        o, u, v = map(np.array, (o, u, v))
        for i in range(n):
            for j in range(n):
                rect(mat, o + u * i / n + v * j / n, u / n, v / n)
    with open(obj, "w") as f:
        f.write("mtllib lamp_gap.mtl\n")
        for p in verts:
            f.write("v %.17g %.17g %.17g\n" % tuple(p))
        mat = None
        for m, line in faces:
            if m != mat:
                f.write("usemtl %s\n" % m)
                mat = m
            f.write(line + "\n")
    return obj


def hrad_means(hrad, obj, args, workdir):
    """Mean irradiance luminance of the floor and of the ceiling, from the element CSV."""
    out = os.path.join(workdir, "elements.csv")
    subprocess.run([hrad, "solve", obj, "--quiet", "--export-elements", out] + args, check=True)
    sums = {"floor": [0.0, 0.0], "ceiling": [0.0, 0.0]}
    with open(out) as f:
        for row in csv.DictReader(f):
            y, ny = float(row["cy"]), float(row["ny"])
            key = "floor" if abs(y) < 1e-9 and ny > 0.5 else \
                "ceiling" if abs(y - 1) < 1e-9 and ny < -0.5 else None
            if key:
                a = float(row["area"])
                e = LUM @ [float(row["irr_r"]), float(row["irr_g"]), float(row["irr_b"])]
                sums[key][0] += a
                sums[key][1] += a * e
    return sums["floor"][1] / sums["floor"][0], sums["ceiling"][1] / sums["ceiling"][0]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrad", nargs="+", default=[os.path.join(ROOT, "build", "hrad")])
    ap.add_argument("--gap", type=float, default=0.001)
    ap.add_argument("--photons", type=int, default=20_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--hrad-args", default="--eps 2e-4 --min-area 1e-4 --visibility-samples 4")
    a = ap.parse_args()
    lamp_y = 1.0 - a.gap
    print("command: bench/lamp_gap.py --gap %g --photons %d --seed %d --hrad-args '%s'"
          % (a.gap, a.photons, a.seed, a.hrad_args))
    f, fe, c, ce = reference(a.photons, lamp_y, a.seed)
    print("reference: floor %.5f +- %.5f, ceiling %.5f +- %.5f (mean irradiance, luminance)"
          % (f, fe, c, ce))
    with tempfile.TemporaryDirectory() as tmp:
        obj = write_scene(tmp, lamp_y)
        for hrad in a.hrad:
            for extra in ([], ["--no-clusters"]):
                hf, hc = hrad_means(hrad, obj, shlex.split(a.hrad_args) + extra, tmp)
                print("%s%s: floor %.5f (%+.2f%%), ceiling %.5f (%+.2f%%)"
                      % (hrad, " --no-clusters" if extra else "", hf, 100 * (hf / f - 1), hc,
                         100 * (hc / c - 1)))


if __name__ == "__main__":
    main()
