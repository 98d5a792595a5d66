#!/usr/bin/env bash
# Render speed of the Cornell box at 1024 x 1024: gather (the default for stills) and smooth,
# against a flat render of the same solution (primary rays only) measured in the same run.
#   bench/render_speed.sh [build-dir]
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
hrad="${1:-$root/build}/hrad"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
scene="$root/scenes/cornell-box/cornell-box.json"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
"$hrad" solve "$scene" --quiet --save "$out/cb.hrad"
best() {  # minimum wall time of 3 runs of: hrad render <args>
  local b=""
  for _ in 1 2 3; do
    local s e
    s=$(date +%s.%N)
    "$hrad" render "$out/cb.hrad" --quiet --width 1024 --height 1024 "$@" -o "$out/img.exr"
    e=$(date +%s.%N)
    b=$(python3 -c "print(min(float('$e')-float('$s'), float('${b:-1e9}')))")
  done
  echo "$b"
}
flat=$(best --mode flat)
smooth=$(best --mode smooth)
gather=$(best --mode gather)
echo "command: hrad render cb.hrad --width 1024 --height 1024 --mode MODE (minimum of 3 runs, solve excluded)"
python3 - "$flat" "$smooth" "$gather" <<'PY'
import sys
flat, smooth, gather = map(float, sys.argv[1:])
print(f"{'mode':8} {'wall s':>8} {'vs flat':>8}")
for name, t in (("flat", flat), ("smooth", smooth), ("gather", gather)):
    print(f"{name:8} {t:8.2f} {t / flat:8.2f}")
PY
