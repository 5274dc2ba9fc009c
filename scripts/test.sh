#!/usr/bin/env bash
# Installs what is missing, builds everything with warnings as errors and runs every test.
# Usage: scripts/test.sh [build-dir]   (the default build dir is ./build)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build}"
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
if [ ! -d "$SHARED/fixtures" ]; then
  echo "test.sh: the shared reference folder is missing at $SHARED (set TAIHRI_SHARED_DIR)" >&2
  exit 1
fi
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_WERROR=ON -DTAIHRI_SHARED_DIR="$SHARED"
ninja -C "$BUILD" -j2
source scripts/test-selection.sh
ctest --test-dir "$BUILD" --output-on-failure -j2 -E "$TAIHRI_SOAK_TESTS"
