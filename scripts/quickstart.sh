#!/usr/bin/env bash
# Installs the dependencies, builds hrad and renders the bundled Cornell box to cornell.png and
# cornell.exr in the current directory.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bash "$root/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$root/build" -j "$(nproc)"
"$root/build/hrad" render "$root/scenes/cornell-box/cornell-box.json" -o cornell.png -o cornell.exr
