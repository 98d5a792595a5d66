#!/usr/bin/env bash
# Installs the dependencies, builds hrad with warnings as errors and runs the test suite.
#   scripts/test.sh          release build + ctest
#   scripts/test.sh --ci     also an AddressSanitizer + UndefinedBehaviorSanitizer build + ctest,
#                            and a short run of each fuzz target (what .ci/run does)
set -euo pipefail
cd "$(dirname "$0")/.."
ci=0
[ "${1:-}" = "--ci" ] && ci=1
jobs=$(nproc)

bash scripts/install-deps.sh
export CCACHE_DIR="${CCACHE_DIR:-$HOME/.cache/ccache}"
# Paths relative to the checkout, so clones in other folders share the cache
export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=true

echo "== release build (warnings are errors)"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DHRAD_WERROR=ON
cmake --build build -j "$jobs"
ctest --test-dir build --output-on-failure -j "$jobs"

if [ "$ci" = 1 ]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build"
  # -O1 with line tables only: sanitizer builds of the CGAL sources are slow enough
  cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DHRAD_WERROR=ON -DHRAD_SANITIZE=ON -DHRAD_BENCH=OFF
  cmake --build build-asan -j "$jobs"
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j "$jobs"

  if command -v clang++ >/dev/null 2>&1 && [ -f fuzz/CMakeLists.txt ]; then
    echo "== fuzz targets (short run)"
    # -O1 with line tables, as the sanitizer build: the solution target instruments the CGAL code
    CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DHRAD_FUZZ=ON \
          -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DHRAD_TESTS=OFF -DHRAD_BENCH=OFF
    cmake --build build-fuzz -j "$jobs" --target hrad_fuzz_targets
    # Seeds: stored ones (fuzz/corpus/T) and those the build made from the bundled scenes
    # (build-fuzz/seeds/T); fuzz_solution's stored ones are its past findings, replayed first
    for t in build-fuzz/fuzz_*; do
      [ -x "$t" ] || continue
      name=$(basename "$t")
      mkdir -p "build-fuzz/corpus-$name"
      seeds=()
      for d in "fuzz/corpus/$name" "build-fuzz/seeds/$name"; do [ -d "$d" ] && seeds+=("$d"); done
      # fuzz_solution's inputs are lists of edits: long ones from the start (the default grows
      # the length slowly, and 30 s of its ~30 runs a second stay at a few edits)
      extra=()
      [ "$name" = fuzz_solution ] && extra=(-len_control=0 -max_len=512)
      "$t" -max_total_time=30 -rss_limit_mb=2048 -timeout=10 "${extra[@]}" \
        "build-fuzz/corpus-$name" "${seeds[@]}"
    done
  fi
fi
