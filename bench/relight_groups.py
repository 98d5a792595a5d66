#!/usr/bin/python3
"""Relighting by light groups against solving, as whole processes.
    bench/relight_groups.py [--hrad build/hrad] [--repeat 5] [--room N] [--skip-room]
Scenes:
  cornell: the bundled Cornell box (one light group, "light"), solved with `hrad solve --save`;
  room: the closed unit room of bench/scaling.py (write_room, N x N quads per face, default 40:
    9604 polygons) with four ceiling lights of their own materials (four light groups), solved
    once (it takes about a minute).
For each: the whole `hrad solve SCENE -q --save sol.hrad` process (minimum over --repeat runs,
once for the room), the whole `hrad relight sol.hrad --emission ...` process mixing the groups
(minimum over --repeat runs), the mix itself as `hrad relight` reports it ("in X ms"), and the
ratio relight / solve; wall seconds and CPU seconds (user + system, of the child) each, as the
machine may be shared. Prints one line per figure.
"""
import argparse
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
from scaling import quads, room_walls, write_obj  # noqa: E402


def write_lit_room(path, n):
    """write_room's closed unit room, lit by four 0.1 x 0.1 lights of four materials"""
    v, f, quad = quads()
    lights = [("lamp_a", 0.25, 0.25), ("lamp_b", 0.75, 0.25), ("lamp_c", 0.25, 0.75),
              ("lamp_d", 0.75, 0.75)]
    for mat, x, z in lights:
        quad(mat, [(x - 0.05, 0.95, z - 0.05), (x + 0.05, 0.95, z - 0.05),
                   (x + 0.05, 0.95, z + 0.05), (x - 0.05, 0.95, z + 0.05)])
    room_walls(quad, n)
    mtl = "".join("newmtl %s\nKd 0 0 0\nKe %s\n" % (m, ke) for (m, _, _), ke in
                  zip(lights, ["20 20 20", "15 12 10", "10 12 15", "25 25 25"]))
    mtl += "newmtl white\nKd 0.7 0.7 0.7\nnewmtl red\nKd 0.7 0.1 0.1\n"
    return write_obj(path, v, f, mtl)


def run(cmd):
    """wall and CPU seconds of the process, and its stderr"""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit("failed (%d): %s\n%s" % (p.returncode, " ".join(cmd), p.stderr))
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, p.stderr


def best(cmd, repeat):
    runs = [run(cmd) for _ in range(repeat)]
    return min(r[0] for r in runs), min(r[1] for r in runs), runs[-1][2]


def bench(name, hrad, scene, emissions, tmp, repeat_solve, repeat):
    sol = os.path.join(tmp, name + ".hrad")
    solve = [hrad, "solve", scene, "-q", "--save", sol]
    relight = [hrad, "relight", sol] + sum((["--emission", e] for e in emissions), [])
    sw, sc, _ = best(solve, repeat_solve)
    rw, rc, err = best(relight, repeat)
    mixes = [float(m) for m in re.findall(r"mixing \d+ light groups .* in ([0-9.]+) ms", err)]
    if not mixes:
        sys.exit("hrad relight did not mix light groups:\n" + err)
    mix_ms = min(float(m) for m in re.findall(
        r"in ([0-9.]+) ms", "".join(run(relight)[2] for _ in range(repeat))))
    print("%s: %s" % (name, " ".join(relight[1:])))
    print("  solve process   %.3f s wall, %.3f s CPU  (%s)" % (sw, sc, " ".join(solve[1:])))
    print("  relight process %.3f s wall, %.3f s CPU" % (rw, rc))
    print("  mix itself      %.3f ms" % mix_ms)
    print("  relight / solve %.3f wall, %.3f CPU" % (rw / sw, rc / sc))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--room", type=int, default=40)
    ap.add_argument("--skip-room", action="store_true")
    a = ap.parse_args()
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print("machine: %s, %d cores, %s; load average %.1f" %
          (cpu, os.cpu_count(), platform.platform(), os.getloadavg()[0]))
    with tempfile.TemporaryDirectory() as tmp:
        bench("cornell", a.hrad, os.path.join(ROOT, "scenes", "cornell-box", "cornell-box.json"),
              ["light=0.5"], tmp, a.repeat, a.repeat)
        if not a.skip_room:
            room = os.path.join(tmp, "room.obj")
            write_lit_room(room, a.room)
            bench("room%d" % a.room, a.hrad, room,
                  ["lamp_a=0.5", "lamp_b=0", "lamp_c=1,0.8,0.6", "lamp_d=2"], tmp, 1, a.repeat)


if __name__ == "__main__":
    main()
