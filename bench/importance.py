#!/usr/bin/python3
"""View importance on a large scene: a row of rooms, the camera in the first one.

    bench/importance.py [--hrad build/hrad] [--rooms 10] [--eps 5e-5] [--ref-factor 8]
                        [--repeat 2] [--width 320] [--height 240] [--workdir DIR]

The scene: one room OBJ (4 x 3 x 4 m, each wall one polygon or three around a doorway, a 0.6 m
ceiling light, a table, the wall at z = 0 red) instanced `rooms` times along +x by the JSON scene's transforms, 0.2 m walls
apart, each room opening into the next through a 1 x 2 m doorway with its jambs. The camera
stands in the first room and looks across it at the doorway to the second.

Three solves, each by `hrad render` of that camera (gather mode, default settings otherwise):
  reference          --view-independent at eps / ref-factor
  view-independent   --view-independent at eps
  importance         the default (refined for the camera's view) at eps
The image error of each against the reference is `hrad compare`'s mean |relative error| over the
channels and its RMSE (luminance); time is the solve's wall time (the render's --stats
time_seconds.solve, minimum of `repeat` runs), elements the hierarchy's element count. Prints a
table and the ratios view-independent / importance.
"""
import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from scaling import ROOT, quads, write_obj  # noqa: E402

W, H, D, T = 4.0, 3.0, 4.0, 0.2  # room width (x), height (y), depth (z); wall thickness
DOOR_Z, DOOR_H = (1.5, 2.5), 2.0


def oriented(quad):
    """quad(mat, pts, normal): adds pts in the order whose normal points along `normal`."""
    def add(mat, pts, n):
        a, b, c = pts[0], pts[1], pts[2]
        u = [b[k] - a[k] for k in range(3)]
        v = [c[k] - a[k] for k in range(3)]
        cross = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        if sum(cross[k] * n[k] for k in range(3)) < 0:
            pts = list(reversed(pts))
        quad(mat, pts)
    return add


def write_room(path):
    v, f, quad = quads()
    add = oriented(quad)
    z0, z1 = DOOR_Z
    # Floor, ceiling and the walls without a door as one polygon each
    add("floor", [(0, 0, 0), (W, 0, 0), (W, 0, D), (0, 0, D)], (0, 1, 0))
    add("white", [(0, H, 0), (W, H, 0), (W, H, D), (0, H, D)], (0, -1, 0))
    add("red", [(0, 0, 0), (W, 0, 0), (W, H, 0), (0, H, 0)], (0, 0, 1))
    add("white", [(0, 0, D), (W, 0, D), (W, H, D), (0, H, D)], (0, 0, -1))
    # The walls with a doorway: beside it and above it
    for x, n in ((0, (1, 0, 0)), (W, (-1, 0, 0))):
        add("white", [(x, 0, 0), (x, 0, z0), (x, H, z0), (x, H, 0)], n)
        add("white", [(x, 0, z1), (x, 0, D), (x, H, D), (x, H, z1)], n)
        add("white", [(x, DOOR_H, z0), (x, DOOR_H, z1), (x, H, z1), (x, H, z0)], n)
    # The doorway's jambs through the wall to the next room (x from W to W + T)
    z0, z1 = DOOR_Z
    add("white", [(W, 0, z0), (W + T, 0, z0), (W + T, DOOR_H, z0), (W, DOOR_H, z0)], (0, 0, 1))
    add("white", [(W, 0, z1), (W + T, 0, z1), (W + T, DOOR_H, z1), (W, DOOR_H, z1)], (0, 0, -1))
    add("white", [(W, DOOR_H, z0), (W + T, DOOR_H, z0), (W + T, DOOR_H, z1), (W, DOOR_H, z1)],
        (0, -1, 0))
    add("floor", [(W, 0, z0), (W + T, 0, z0), (W + T, 0, z1), (W, 0, z1)], (0, 1, 0))
    # The light, 1 cm below the ceiling, facing down
    c, h = 0.3, H - 0.01
    add("light", [(W / 2 - c, h, D / 2 - c), (W / 2 + c, h, D / 2 - c), (W / 2 + c, h, D / 2 + c),
                  (W / 2 - c, h, D / 2 + c)], (0, -1, 0))
    # A table: a 1 x 1 top 0.8 m up and its four sides
    x0, x1, zt0, zt1, ht = 2.4, 3.4, 0.6, 1.6, 0.8
    add("wood", [(x0, ht, zt0), (x1, ht, zt0), (x1, ht, zt1), (x0, ht, zt1)], (0, 1, 0))
    add("wood", [(x0, 0, zt0), (x1, 0, zt0), (x1, ht, zt0), (x0, ht, zt0)], (0, 0, -1))
    add("wood", [(x0, 0, zt1), (x1, 0, zt1), (x1, ht, zt1), (x0, ht, zt1)], (0, 0, 1))
    add("wood", [(x0, 0, zt0), (x0, 0, zt1), (x0, ht, zt1), (x0, ht, zt0)], (-1, 0, 0))
    add("wood", [(x1, 0, zt0), (x1, 0, zt1), (x1, ht, zt1), (x1, ht, zt0)], (1, 0, 0))
    return write_obj(path, v, f, "newmtl light\nKd 0 0 0\nKe 5 5 5\nnewmtl white\nKd 0.7 0.7 0.7\n"
                     "newmtl floor\nKd 0.45 0.45 0.45\nnewmtl red\nKd 0.7 0.15 0.1\n"
                     "newmtl wood\nKd 0.5 0.35 0.2\n")


def write_scene(workdir, rooms, width, height):
    faces = write_room(os.path.join(workdir, "room.obj"))
    scene = {
        "hrad_scene": 1,
        "geometry": [{"file": "room.obj", "transform": {"translate": [i * (W + T), 0, 0]}}
                     for i in range(rooms)],
        "cameras": {"view": {"eye": [0.6, 1.6, 3.4], "target": [W, 1.1, 2.0], "fov": 60,
                             "width": width, "height": height}},
        "render": {"camera": "view"},
    }
    path = os.path.join(workdir, "rooms.json")
    with open(path, "w") as out:
        json.dump(scene, out, indent=1)
    return path, faces * rooms


def render(hrad, scene, out, eps, extra, repeat):
    best = None
    for _ in range(repeat):
        st = out[:-4] + ".json"
        cmd = [hrad, "render", scene, "-q", "--eps", "%g" % eps, "-o", out, "--stats", st] + extra
        subprocess.run(cmd, check=True)
        j = json.load(open(st))
        if best is None or j["time_seconds"]["solve"] < best["time_seconds"]["solve"]:
            best = j
    return cmd, best


def compare(hrad, a, b):
    text = subprocess.run([hrad, "compare", a, b], check=True, capture_output=True,
                          text=True).stdout
    rel = float(re.search(r"over channels: ([0-9.]+)%", text).group(1))
    rmse = [float(line.split()[5]) for line in text.splitlines() if line[:1] in "RGB"
            and len(line.split()) == 7]
    lum = 0.2126 * rmse[0] + 0.7152 * rmse[1] + 0.0722 * rmse[2]
    return rel, lum


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hrad", default=os.path.join(ROOT, "build", "hrad"))
    ap.add_argument("--rooms", type=int, default=10)
    ap.add_argument("--eps", type=float, default=5e-5)
    ap.add_argument("--ref-factor", type=float, default=8.0)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--workdir")
    args = ap.parse_args()
    work = args.workdir or tempfile.mkdtemp(prefix="hrad-importance-")
    os.makedirs(work, exist_ok=True)
    scene, polys = write_scene(work, args.rooms, args.width, args.height)
    print("machine: %s, %s, %d hardware threads" % (platform.node(), platform.processor() or
                                                     platform.machine(), os.cpu_count()))
    print("command: %s" % " ".join(sys.argv))
    print("scene: %d rooms, %d input polygons (%s)" % (args.rooms, polys, scene))
    runs = [("reference", args.eps / args.ref_factor, ["--view-independent"], 1),
            ("view-independent", args.eps, ["--view-independent"], args.repeat),
            ("importance", args.eps, [], args.repeat)]
    res = {}
    for name, eps, extra, repeat in runs:
        out = os.path.join(work, name + ".exr")
        cmd, j = render(args.hrad, scene, out, eps, extra, repeat)
        res[name] = (out, j)
        print("%-17s %s" % (name + ":", " ".join(cmd[1:])))
    print("%-17s %10s %10s %10s %10s %12s" % ("solve", "eps", "elements", "solve s", "mean|rel|",
                                              "rmse(Y)"))
    figures = {}
    for name, eps, _, _ in runs:
        out, j = res[name]
        rel, rmse = (0.0, 0.0) if name == "reference" else compare(args.hrad, out,
                                                                    res["reference"][0])
        figures[name] = (j["counts"]["elements"], j["time_seconds"]["solve"], rel, rmse)
        print("%-17s %10.3g %10d %10.3f %9.3f%% %12.4g" % (name, eps, *figures[name]))
    vi, imp = figures["view-independent"], figures["importance"]
    print("ratios view-independent / importance: elements %.1f, solve time %.1f, "
          "image error (mean|rel|) %.2f, rmse %.2f" % (vi[0] / imp[0], vi[1] / imp[1],
                                                       vi[2] / imp[2], vi[3] / imp[3]))


if __name__ == "__main__":
    main()
