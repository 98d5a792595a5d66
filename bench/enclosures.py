#!/usr/bin/python3
"""Closed rooms against their closed forms over a sweep of reflectances.

    bench/enclosures.py [--hrad build/hrad] [--rho 0.2 0.5 0.8 0.9 0.99 0.999 0.9999]
                        [--scene cube furnace sealed] [--quality Q] [--eps X]

Scenes (every surface, the lamp's front included, of reflectance rho):
  cube: the integrating cube of CIE 171:2006 test case 5.8 (scenes/integrating-cube): a unit
    cube whose ceiling is a 3 x 3 grid of quads, the middle one (0.1 x 0.1) the lamp.
    Sumpner's relation: the area-weighted mean irradiance over the whole inner surface is
    Phi / (S (1 - rho)), S the inner area (6).
  furnace: the furnace of scenes/furnace (a unit cube of 2 x 2 quads a face) with one ceiling
    quad alone emitting: the same closed form.
  sealed: a unit box and a one-sided 0.2 x 0.2 lamp facing down 5 cm under its ceiling; light
    reaching the lamp's back is absorbed by it (a black back face), so Sumpner does not apply:
    emitted = absorbed by the fronts + absorbed by the back faces, and nothing escapes.
For each, hrad's mean irradiance (from --export-elements) against the closed form, and the
energy report of --stats: `balance` is (emitted - absorbed - absorbed by back faces - escaped)
/ emitted.
"""
import argparse
import csv
import json
import os
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def box_faces(n):
    """The six inward faces of the unit cube as n x n quads: (face name, 4 corners)."""
    faces = [
        ("floor", (0, 0, 0), (0, 0, 1), (1, 0, 0)),
        ("ceiling", (0, 1, 0), (1, 0, 0), (0, 0, 1)),
        ("back", (0, 0, 0), (1, 0, 0), (0, 1, 0)),
        ("front", (0, 0, 1), (0, 1, 0), (1, 0, 0)),
        ("left", (0, 0, 0), (0, 1, 0), (0, 0, 1)),
        ("right", (1, 0, 0), (0, 0, 1), (0, 1, 0)),
    ]
    out = []
    for name, o, u, v in faces:
        for i in range(n):
            for j in range(n):
                def at(a, b):
                    return tuple(o[k] + u[k] * a / n + v[k] * b / n for k in range(3))
                out.append((name, [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]))
    return out


def write_scene(path, rho, quads, ke=(1.0, 1.0, 1.0)):
    """quads: [(material 'wall' or 'lamp', corners)]; writes path (OBJ) and its MTL."""
    mtl = path[:-4] + ".mtl"
    with open(mtl, "w") as m:
        m.write("newmtl wall\nKd %.17g %.17g %.17g\n" % ((rho,) * 3))
        m.write("newmtl lamp\nKd %.17g %.17g %.17g\nKe %g %g %g\n" % ((rho,) * 3 + tuple(ke)))
    with open(path, "w") as o:
        o.write("mtllib %s\n" % os.path.basename(mtl))
        nv = 0
        for mat, pts in quads:
            o.write("usemtl %s\n" % mat)
            for p in pts:
                o.write("v %.17g %.17g %.17g\n" % p)
            o.write("f %s\n" % " ".join(str(nv + k + 1) for k in range(len(pts))))
            nv += len(pts)


def cube_quads(lamp=0.1):
    """The integrating cube: walls of one quad each, the ceiling a 3 x 3 grid around the lamp."""
    quads = [("wall", pts) for name, pts in box_faces(1) if name != "ceiling"]
    a, b = 0.5 - lamp / 2, 0.5 + lamp / 2
    cuts = [0.0, a, b, 1.0]
    for i in range(3):
        for k in range(3):
            x0, x1, z0, z1 = cuts[i], cuts[i + 1], cuts[k], cuts[k + 1]
            # facing down (-y): counter-clockwise seen from below
            pts = [(x0, 1.0, z0), (x1, 1.0, z0), (x1, 1.0, z1), (x0, 1.0, z1)]
            quads.append(("lamp" if (i, k) == (1, 1) else "wall", pts))
    return quads


def furnace_quads():
    quads = []
    lit = False
    for name, pts in box_faces(2):
        if name == "ceiling" and not lit:
            quads.append(("lamp", pts))
            lit = True
        else:
            quads.append(("wall", pts))
    return quads


def sealed_quads(size=0.2, gap=0.05):
    quads = [("wall", pts) for _, pts in box_faces(1)]
    a, b, y = 0.5 - size / 2, 0.5 + size / 2, 1.0 - gap
    quads.append(("lamp", [(a, y, a), (b, y, a), (b, y, b), (a, y, b)]))
    return quads


def solve(hrad, obj, extra):
    stats, elems = obj[:-4] + ".json", obj[:-4] + ".csv"
    subprocess.run([hrad, "solve", obj, "--quiet", "--stats", stats, "--export-elements", elems]
                   + extra, check=True, stderr=subprocess.DEVNULL)
    s = json.load(open(stats))
    sumAH, S = 0.0, 0.0
    with open(elems) as f:
        for row in csv.DictReader(f):
            a = float(row["area"])
            h = (0.2126 * float(row["irr_r"]) + 0.7152 * float(row["irr_g"])
                 + 0.0722 * float(row["irr_b"]))
            sumAH += a * h
            S += a
    return s, sumAH, S


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--rho", type=float, nargs="+",
                    default=[0.2, 0.5, 0.8, 0.9, 0.99, 0.999, 0.9999])
    ap.add_argument("--scene", nargs="+", default=["cube", "furnace", "sealed"])
    ap.add_argument("--quality")
    ap.add_argument("--eps")
    a = ap.parse_args()
    extra = []
    if a.quality:
        extra += ["--quality", a.quality]
    if a.eps:
        extra += ["--eps", a.eps]
    print("command: bench/enclosures.py --rho %s --scene %s%s"
          % (" ".join("%g" % r for r in a.rho), " ".join(a.scene),
             "".join(" " + x for x in extra)))
    print("%-8s %7s %12s %11s %11s %11s %11s %8s %7s %7s" %
          ("scene", "rho", "sumpner_err", "absorbed", "back", "escaped", "balance", "links",
           "iters", "time_s"))
    builders = {"cube": cube_quads, "furnace": furnace_quads, "sealed": sealed_quads}
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.scene:
            for rho in a.rho:
                obj = os.path.join(tmp, "%s.obj" % name)
                quads = builders[name]()
                write_scene(obj, rho, quads)
                s, sumAH, S = solve(a.hrad, obj, extra)
                e = s["energy"]
                emitted = (0.2126 * e["emitted_w"][0] + 0.7152 * e["emitted_w"][1]
                           + 0.0722 * e["emitted_w"][2])
                sumpner = emitted / (S * (1.0 - rho))
                err = (sumAH / S) / sumpner - 1.0 if name != "sealed" else float("nan")
                print("%-8s %7g %+12.3e %11.6f %11.6f %11.3e %+11.3e %8d %7d %7.2f" % (
                    name, rho, err, e["absorbed_fraction"], e.get("absorbed_back_fraction", 0.0),
                    e["escaped_fraction"], e["balance_error_fraction"], s["counts"]["links"],
                    s["iterations"], s["time_seconds"]["solve_total"]), flush=True)


if __name__ == "__main__":
    main()
