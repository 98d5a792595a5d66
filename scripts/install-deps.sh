#!/usr/bin/env bash
# Installs everything hrad needs to build, test and benchmark, from Debian 12 packages only.
set -euo pipefail
pkgs=(
  build-essential cmake ninja-build ccache pkg-config
  libcgal-dev libgmp-dev libmpfr-dev libboost-dev
  libembree-dev libtbb-dev libglm-dev libopenexr-dev libeigen3-dev
  doctest-dev libcli11-dev nlohmann-json3-dev libstb-dev libtinygltf-dev
  libassimp-dev python3 python3-numpy python3-matplotlib
  clang libclang-rt-14-dev
)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
