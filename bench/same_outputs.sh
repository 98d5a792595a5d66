#!/usr/bin/env bash
# Shows that two hrad binaries give the same results, byte for byte, on every bundled scene and
# on a room whose patches gather on cluster links: the element export of a solve (gather,
# shooting and exact), the still rendered from that solve in each mode, and the same still
# rendered from the solution file the solve saved (so saving and loading change nothing).
#   bench/same_outputs.sh OLD_HRAD NEW_HRAD [WORKDIR]
# Exits 0 when every output of NEW equals OLD's and each binary's solution renders as its solve;
# prints each difference otherwise. Used to check refactorings that must not change any result.
# A scene OLD cannot solve (one with light sources or keys older binaries do not know) is listed
# as skipped and compared no further; every other scene is compared in full, NEW included. Where a
# binary refuses an output (shooting or the exact solve of a scene lit by sky, sun or luminaires;
# before solution format 9, also a saved solution of such a scene), "refused" stands in its place
# and is compared like any output.
set -euo pipefail
old=$(realpath "$1") new=$(realpath "$2")
work=${3:-$(mktemp -d)}
root="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$work"
scenes=("$root"/scenes/*/*.json)
for d in "$root"/scenes/*/; do
  ls "$d"*.json >/dev/null 2>&1 && continue
  scenes+=("$d"*.obj)
done
# A room of 8 x 8 quads per face (bench/scaling.py), whose patches gather on cluster links
mkdir -p "$work/scenes"
python3 - "$root/bench" "$work/scenes/room8.obj" <<'PY'
import importlib.util, sys
spec = importlib.util.spec_from_file_location("scaling", sys.argv[1] + "/scaling.py")
m = importlib.util.module_from_spec(spec)
spec.loader.exec_module(m)
m.write_room(sys.argv[2], 8)
PY
scenes+=("$work/scenes/room8.obj")
status=0
run() {  # binary tag scene
  local bin=$1 tag=$2 scene=$3 name out
  name=$(basename "${scene%.*}")
  out="$work/$tag/$name"
  mkdir -p "$out"
  if "$bin" solve "$scene" -q --threads 2 --export-elements "$out/elements.csv" \
    --save "$out/sol.hrad" >/dev/null 2>&1; then
    echo "saved" >"$out/saved.txt"
  else  # a solution it cannot save: the solve alone, which must succeed
    echo "refused" >"$out/saved.txt"
    rm -f "$out/sol.hrad"
    "$bin" solve "$scene" -q --threads 2 --export-elements "$out/elements.csv"
  fi
  for solver in shoot exact; do
    "$bin" solve "$scene" -q --threads 2 --solver "$solver" --export-elements "$out/$solver.csv" \
      >/dev/null 2>&1 || echo "refused" >"$out/$solver.csv"
  done
  # A binary that refines stills for their view by default renders them view-independent here,
  # as the solve and the saved solution are
  local vi=()
  if [[ $("$bin" render --help 2>&1) == *--view-independent* ]]; then vi=(--view-independent); fi
  for mode in flat smooth gather; do
    "$bin" render "$scene" -q --threads 2 --mode "$mode" --width 48 --height 48 --spp 2 \
      "${vi[@]}" -o "$out/$mode.exr"
    [ -f "$out/sol.hrad" ] || continue
    "$bin" render "$out/sol.hrad" -q --threads 2 --mode "$mode" --width 48 --height 48 --spp 2 \
      -o "$out/$mode-from-solution.exr"
    if ! cmp -s "$out/$mode.exr" "$out/$mode-from-solution.exr"; then
      echo "DIFFERENT: $tag $name: $mode still from the saved solution differs from the solve's"
      status=1
    fi
  done
}
for scene in "${scenes[@]}"; do
  name=$(basename "${scene%.*}")
  # OLD refuses a scene it cannot read with exit code 2 and an error naming the scene file; any
  # other failure (a crash, an error elsewhere) is a failure of the comparison
  mkdir -p "$work/old/$name"
  rc=0
  "$old" solve "$scene" -q --threads 2 --export-elements "$work/old/$name/elements.csv" \
    >/dev/null 2>"$work/old/$name/solve.log" || rc=$?
  if [ "$rc" -ne 0 ]; then
    if [ "$rc" -eq 2 ] && grep -qF "hrad: error: $scene" "$work/old/$name/solve.log"; then
      echo "skipped: $name: OLD cannot solve it: $(head -n 1 "$work/old/$name/solve.log")"
    else
      echo "FAILED: $name: OLD exits with $rc: $(head -n 3 "$work/old/$name/solve.log")"
      status=1
    fi
    continue
  fi
  run "$old" old "$scene"
  run "$new" new "$scene"
  for f in elements.csv saved.txt shoot.csv exact.csv flat.exr smooth.exr gather.exr; do
    if cmp -s "$work/old/$name/$f" "$work/new/$name/$f"; then
      echo "same: $name $f"
    else
      echo "DIFFERENT: $name $f"
      status=1
    fi
  done
done
exit $status
