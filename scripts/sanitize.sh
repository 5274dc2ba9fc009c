#!/usr/bin/env bash
# Builds the project with AddressSanitizer and UndefinedBehaviorSanitizer (Debug, -O1) and runs
# the whole test suite under them. Usage: scripts/sanitize.sh [build-dir]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build-asan}"
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" \
  -DTAIHRI_SANITIZE=address,undefined -DTAIHRI_WERROR=ON -DTAIHRI_SHARED_DIR="$SHARED"
ninja -C "$BUILD" -j2
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The demo model's 200 held-out images exceed ctest's 10-minute limit under the sanitizers (q8
# took 6 minutes, f32 is about 4 times slower); 40 run the same code, as in the emulated-ISA runs
# (scripts/test-x86-isas.sh).
export TAIHRI_DEMO_TEST_IMAGES="${TAIHRI_DEMO_TEST_IMAGES:-40}"
# Under the sanitizers the serve tests' shorter load runs stand for the soak.
source scripts/test-selection.sh
ctest --test-dir "$BUILD" --output-on-failure -j2 -E "$TAIHRI_SOAK_TESTS"
