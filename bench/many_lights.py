#!/usr/bin/python3
"""Many small lights in one closed room: energy balance, links and time against the light count.

    bench/many_lights.py [--hrad build/hrad] [--lights 100 1000 10000] [--quality Q] [--eps X]
                         [--hang H]

A closed 4 x 3 x 4 room (+y up; floor, ceiling and walls one quad each, reflectance 0.7) whose
ceiling carries an n x n grid of one-sided square lamps facing down, `--hang` under the ceiling
(default 0.01; 0 puts them flush with it, sharing its plane), each of side 1.6 / n (so they cover
the same 16% of the ceiling's middle whatever their number) and of the same radiance (the total
power is the same for every count). For each count: the energy report of --stats (absorbed, of
it by the lamps' black backs, escaped, balance error), the links, the solve time and its peak
memory (from /usr/bin/time when present).
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
W, H, D = 4.0, 3.0, 4.0


def write_room(path, lights, hang):
    n = int(round(math.sqrt(lights)))
    assert n * n == lights, "the light count must be a square"
    mtl = path[:-4] + ".mtl"
    with open(mtl, "w") as m:
        m.write("newmtl wall\nKd 0.7 0.7 0.7\n")
        m.write("newmtl lamp\nKd 0 0 0\nKe 10 10 10\n")
    quads = [
        ("wall", [(0, 0, 0), (0, 0, D), (W, 0, D), (W, 0, 0)]),  # floor, +y
        ("wall", [(0, H, 0), (W, H, 0), (W, H, D), (0, H, D)]),  # ceiling, -y
        ("wall", [(0, 0, 0), (W, 0, 0), (W, H, 0), (0, H, 0)]),  # z = 0, +z
        ("wall", [(0, 0, D), (0, H, D), (W, H, D), (W, 0, D)]),  # z = D, -z
        ("wall", [(0, 0, 0), (0, H, 0), (0, H, D), (0, 0, D)]),  # x = 0, +x
        ("wall", [(W, 0, 0), (W, 0, D), (W, H, D), (W, H, 0)]),  # x = W, -x
    ]
    side, pitch = 1.6 / n, 2.4 / n  # the lamps fill 1.6 / 2.4 of a 2.4 m square in the middle
    y = H - hang
    for i in range(n):
        for k in range(n):
            x0 = 0.8 + i * pitch + (pitch - side) / 2
            z0 = 0.8 + k * pitch + (pitch - side) / 2
            quads.append(("lamp", [(x0, y, z0), (x0 + side, y, z0), (x0 + side, y, z0 + side),
                                   (x0, y, z0 + side)]))  # facing down
    with open(path, "w") as o:
        o.write("mtllib %s\n" % os.path.basename(mtl))
        nv = 0
        current = None
        for mat, pts in quads:
            if mat != current:
                o.write("usemtl %s\n" % mat)
                current = mat
            for p in pts:
                o.write("v %.9g %.9g %.9g\n" % p)
            o.write("f %s\n" % " ".join(str(nv + j + 1) for j in range(len(pts))))
            nv += len(pts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--lights", type=int, nargs="+", default=[100, 1024, 10000])
    ap.add_argument("--quality")
    ap.add_argument("--eps")
    ap.add_argument("--hang", type=float, default=0.01)
    a = ap.parse_args()
    extra = []
    if a.quality:
        extra += ["--quality", a.quality]
    if a.eps:
        extra += ["--eps", a.eps]
    timer = shutil.which("time") or ("/usr/bin/time" if os.path.exists("/usr/bin/time") else None)
    print("command: bench/many_lights.py --lights %s --hang %g%s"
          % (" ".join(str(n) for n in a.lights), a.hang, "".join(" " + x for x in extra)))
    print("%7s %9s %9s %10s %10s %9s %10s %9s %8s" % (
        "lights", "patches", "absorbed", "of it back", "escaped", "balance", "links",
        "time_s", "peak_MB"))
    with tempfile.TemporaryDirectory() as tmp:
        for n in a.lights:
            obj = os.path.join(tmp, "lights_%d.obj" % n)
            write_room(obj, n, a.hang)
            stats = obj[:-4] + ".json"
            cmd = [a.hrad, "solve", obj, "--quiet", "--stats", stats] + extra
            peak = float("nan")
            if timer:
                r = subprocess.run([timer, "-f", "%M"] + cmd, check=True,
                                   stderr=subprocess.PIPE, text=True)
                lines = [x for x in r.stderr.strip().splitlines() if x.strip().isdigit()]
                if lines:
                    peak = int(lines[-1]) / 1024.0
            else:
                subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
            s = json.load(open(stats))
            e = s["energy"]
            print("%7d %9d %9.5f %10.5f %10.3e %+9.2e %10d %9.2f %8.0f" % (
                n, s["counts"]["patches"], e["absorbed_fraction"],
                e.get("absorbed_back_fraction", 0.0), e["escaped_fraction"],
                e["balance_error_fraction"], s["counts"]["links"],
                s["time_seconds"]["solve_total"], peak), flush=True)


if __name__ == "__main__":
    main()
