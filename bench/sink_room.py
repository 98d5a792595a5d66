#!/usr/bin/python3
"""Reflectance near 1 around a sink: hrad's energy split against a photon tracer.

    bench/sink_room.py [--hrad build/hrad] [--rho 0.9 0.95 0.99] [--photons 200000] [--gap 0.1]

A closed 5 x 4 x 5 room (+y up) whose every surface, the lamp's front included, has reflectance
rho; a one-sided 1 x 1 lamp facing down hangs `gap` under the ceiling, and its black back
absorbs whatever reaches it. Of the emitted power, the fraction absorbed by the surfaces
(1 - rho of every bounce) and the fraction lost on the lamp's back add up to 1. The reference
traces photons from the lamp (cosine-distributed, absorbed with probability 1 - rho at each
bounce; numpy, seeded, about +-0.2% at 200 000 photons). hrad reports the same split in --stats,
at the default quality: `absorbed_fraction` minus its part `absorbed_back_fraction` (the lamp's
black back), and that part (plus `escaped_fraction`, which a sealed room keeps at 0).
"""
import argparse
import json
import os
import subprocess
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
W, H, D = 5.0, 4.0, 5.0


def cosine_directions(rng, normals):
    k = len(normals)
    u1, u2 = rng.random(k), rng.random(k)
    r, phi = np.sqrt(u1), 2.0 * np.pi * u2
    a, b, c = r * np.cos(phi), np.sqrt(1.0 - u1), r * np.sin(phi)
    d = np.zeros((k, 3))
    axis = np.argmax(np.abs(normals), axis=1)
    sign = np.sign(normals[np.arange(k), axis])
    for ax in range(3):
        m = axis == ax
        others = [i for i in range(3) if i != ax]
        d[m, ax] = b[m] * sign[m]
        d[m, others[0]] = a[m]
        d[m, others[1]] = c[m]
    return d


def trace(rho, photons, lamp_y, seed=1):
    """Fractions of the emitted power absorbed by the surfaces and by the lamp's back."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([2 + rng.random(photons), np.full(photons, lamp_y), 2 + rng.random(photons)])
    d = cosine_directions(rng, np.tile([0.0, -1.0, 0.0], (photons, 1)))
    alive = np.ones(photons, bool)
    absorbed = back = 0
    while alive.any():
        idx = np.nonzero(alive)[0]
        P, Dir = p[idx], d[idx]
        t = np.full(len(idx), np.inf)
        normal = np.zeros((len(idx), 3))
        onBack = np.zeros(len(idx), bool)
        with np.errstate(divide="ignore", invalid="ignore"):
            for ax, size in enumerate((W, H, D)):
                for plane, sign in ((0.0, 1.0), (size, -1.0)):
                    tt = (plane - P[:, ax]) / Dir[:, ax]
                    ok = (tt > 1e-9) & (tt < t)
                    t[ok] = tt[ok]
                    normal[ok] = 0.0
                    normal[ok, ax] = sign
                    onBack[ok] = False
            tt = (lamp_y - P[:, 1]) / Dir[:, 1]
            x, z = P[:, 0] + tt * Dir[:, 0], P[:, 2] + tt * Dir[:, 2]
            ok = (tt > 1e-9) & (tt < t) & (x >= 2) & (x <= 3) & (z >= 2) & (z <= 3)
            t[ok] = tt[ok]
            onBack[ok] = Dir[ok, 1] < 0  # coming down onto the lamp's top
            normal[ok] = [0.0, -1.0, 0.0]
        hitP = P + t[:, None] * Dir
        back += int(onBack.sum())
        survive = rng.random(len(idx)) < rho
        absorbed += int((~survive & ~onBack).sum())
        keep = survive & ~onBack
        alive[idx[~keep]] = False
        k = idx[keep]
        p[k] = hitP[keep]
        d[k] = cosine_directions(rng, normal[keep])
    return absorbed / photons, back / photons


def hrad_split(hrad, rho, lamp_y, workdir):
    mtl = os.path.join(workdir, "sink.mtl")
    obj = os.path.join(workdir, "sink.obj")
    with open(mtl, "w") as f:
        f.write("newmtl white\nKd %g %g %g\nnewmtl lamp\nKd %g %g %g\nKe 5 5 5\n" % ((rho,) * 6))
    v = [(0, 0, 0), (W, 0, 0), (W, 0, D), (0, 0, D), (0, H, 0), (W, H, 0), (W, H, D), (0, H, D),
         (2, lamp_y, 2), (3, lamp_y, 2), (3, lamp_y, 3), (2, lamp_y, 3)]
    faces = ["1 4 3 2", "5 6 7 8", "1 2 6 5", "2 3 7 6", "3 4 8 7", "4 1 5 8"]
    with open(obj, "w") as f:
        f.write("mtllib sink.mtl\n")
        for p in v:
            f.write("v %g %g %g\n" % p)
        f.write("usemtl white\n" + "".join("f %s\n" % x for x in faces))
        f.write("usemtl lamp\nf 9 10 11 12\n")
    stats = os.path.join(workdir, "stats.json")
    subprocess.run([hrad, "solve", obj, "--quiet", "--stats", stats], check=True,
                   stderr=subprocess.DEVNULL)
    e = json.load(open(stats))["energy"]
    # The lamp's back is a black reversed copy (docs/algorithms.md): what it absorbs is reported
    # apart, as part of `absorbed`; a build that predates it reports that light as escaped
    back = e.get("absorbed_back_fraction", 0.0)
    return (e["absorbed_fraction"] - back, back + e["escaped_fraction"], e["escaped_fraction"],
            e["balance_error_fraction"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--rho", type=float, nargs="+", default=[0.5, 0.9, 0.95, 0.99])
    ap.add_argument("--photons", type=int, default=200000)
    ap.add_argument("--gap", type=float, default=0.1)
    a = ap.parse_args()
    lamp_y = H - a.gap
    print("command: bench/sink_room.py --rho %s --photons %d --gap %g"
          % (" ".join("%g" % r for r in a.rho), a.photons, a.gap))
    print("%6s  %18s  %18s  %10s  %10s" % ("rho", "absorbed hrad/ref", "lamp back hrad/ref",
                                           "escaped", "balance"))
    with tempfile.TemporaryDirectory() as tmp:
        for rho in a.rho:
            ref_abs, ref_back = trace(rho, a.photons, lamp_y)
            absorbed, back, escaped, balance = hrad_split(a.hrad, rho, lamp_y, tmp)
            print("%6g  %8.4f / %-7.4f  %8.4f / %-7.4f  %10.3e  %+9.4f"
                  % (rho, absorbed, ref_abs, back, ref_back, escaped, balance), flush=True)


if __name__ == "__main__":
    main()
