#!/usr/bin/env bash
# Installs what is missing, builds taihri and runs the demo: converts the tiny Qwen3-VL fixture and
# prints its model summary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_SHARED_DIR="$SHARED" >/dev/null
ninja -C build -j2 taihri
build/bin/taihri convert "$SHARED/fixtures/qwen3vl-tiny" build/demo-tiny.taihri
build/bin/taihri inspect build/demo-tiny.taihri
