#!/usr/bin/env python3
"""Solve cuts of a real model (lost-empire by default) with one or two hrad builds.

Each cut is the model's faces whose centroid lies in a box (bench/textures/crop_obj.py), with the
model's MTL and textures beside it. Every solve runs under /usr/bin/time; the table gives wall and
CPU time, CPU utilisation (user / wall), peak RSS, links, the energy balance and the solve's own
phases from --stats, and the ratios of the baseline build to the tested one in the same run.

  /usr/bin/python3 bench/real_scenes.py --hrad build/hrad --baseline OLD/hrad [--cuts small mid]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
MODEL = os.path.join(HERE, "..", "..", "shared", "scenes-wild", "lost-empire", "lost_empire.obj")
# name: (box lo, box hi) in the model's coordinates; "full" is the whole model
CUTS = {
    "small": ((3, 5, 36), (22, 24, 68)),  # 5 607 quads around the lava fall
    "mid": ((-10, -1, 25), (30, 30, 85)),  # 23 684 quads
    "full": None,  # 112 499 quads
}


def prepare(model, cut, tmp):
    if CUTS[cut] is None:
        return model
    out = os.path.join(tmp, "cut-%s.obj" % cut)
    if not os.path.exists(out):
        lo, hi = CUTS[cut]
        subprocess.run([sys.executable, os.path.join(HERE, "textures", "crop_obj.py"), model, out]
                       + [str(v) for v in lo + hi], check=True, stdout=subprocess.DEVNULL)
        # the model's materials and textures beside the cut
        src = os.path.dirname(os.path.abspath(model))
        for f in os.listdir(src):
            if f.endswith((".mtl", ".png", ".jpg")) and not os.path.exists(os.path.join(tmp, f)):
                os.symlink(os.path.join(src, f), os.path.join(tmp, f))
    return out


def solve(hrad, obj, quality, extra, tmp, timeout):
    stats = os.path.join(tmp, "stats.json")
    if os.path.exists(stats):
        os.remove(stats)
    timing = os.path.join(tmp, "time.txt")
    cmd = ["/usr/bin/time", "-o", timing, "-f", "%e %U %S %M", hrad, "solve", obj, "-q",
           "--quality", quality, "--stats", stats] + extra
    try:
        subprocess.run(cmd, check=True, timeout=timeout, stdout=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return None
    wall, user, system, rss = open(timing).read().split()[-4:]
    s = json.load(open(stats))
    c, t = s["counts"], s["time_seconds"]
    return {
        "wall": float(wall), "cpu": float(user) + float(system), "util": float(user) / float(wall),
        "rss": int(rss) / 1024.0, "patches": c["patches"], "links": c["links"],
        "cluster": c["cluster_links"], "balance": s["energy"]["balance_error_fraction"],
        "absorbed": s["energy"]["absorbed_fraction"], "linking": t["linking"],
        "balancing": t["linking_enclosure_test"], "iterating": t["iterating"],
        "iterations": s["iterations"],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--hrad", required=True)
    ap.add_argument("--baseline", help="an older build, solved one after the other with --hrad")
    ap.add_argument("--model", default=MODEL)
    ap.add_argument("--cuts", nargs="+", default=["small", "mid"], choices=sorted(CUTS))
    ap.add_argument("--quality", default="draft")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each; the fastest is kept")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per solve")
    ap.add_argument("--tmp", help="directory for the cuts (default: a temporary one)")
    ap.add_argument("extra", nargs="*", help="further options for hrad solve (after --)")
    a = ap.parse_args()
    tmp = a.tmp or tempfile.mkdtemp(prefix="hrad-real-")
    os.makedirs(tmp, exist_ok=True)
    builds = [("tested", a.hrad)] + ([("baseline", a.baseline)] if a.baseline else [])
    print("command: %s" % " ".join(sys.argv))
    print("%-6s %-8s %8s %9s %8s %5s %8s %9s %10s %7s %9s %9s %9s %6s" % (
        "cut", "build", "patches", "wall s", "CPU s", "util", "RSS MB", "links", "cluster",
        "balance", "linking", "balance s", "iterate", "ns/l/i"))
    for cut in a.cuts:
        obj = prepare(a.model, cut, tmp)
        rows = {}
        for name, hrad in builds:
            best = None
            for _ in range(a.repeat):
                r = solve(hrad, obj, a.quality, a.extra, tmp, a.timeout)
                if r and (best is None or r["wall"] < best["wall"]):
                    best = r
            rows[name] = best
            if best is None:
                print("%-6s %-8s stopped after %g s" % (cut, name, a.timeout))
                continue
            ns = 1e9 * best["iterating"] / max(1, best["iterations"]) / max(
                1, best["links"] + best["cluster"])
            print("%-6s %-8s %8d %9.2f %8.2f %5.2f %8.0f %9d %10d %+7.2e %9.2f %9.2f %9.2f %6.0f" % (
                cut, name, best["patches"], best["wall"], best["cpu"], best["util"], best["rss"],
                best["links"], best["cluster"], best["balance"], best["linking"],
                best["balancing"], best["iterating"], ns))
        if rows.get("tested") and rows.get("baseline"):
            t, b = rows["tested"], rows["baseline"]
            print("%-6s ratios baseline / tested: wall %.2f, CPU %.2f, peak RSS %.2f" % (
                cut, b["wall"] / t["wall"], b["cpu"] / t["cpu"], b["rss"] / t["rss"]))


if __name__ == "__main__":
    main()
