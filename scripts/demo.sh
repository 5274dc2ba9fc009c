#!/usr/bin/env bash
# Installs what is missing, builds taihri and runs the demo: converts the tiny Qwen3-VL fixture
# (random weights from transformers' test setup), prints its summary, and runs one TAIHRI request
# on the fixture image, writing build/demo.json and the overlay build/demo.png. The weights are
# random, so the keypoints are valid but meaningless until a trained model is shipped.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_SHARED_DIR="$SHARED" >/dev/null
ninja -C build -j2 taihri
build/bin/taihri convert "$SHARED/fixtures/qwen3vl-tiny" build/demo-tiny.taihri
build/bin/taihri inspect build/demo-tiny.taihri --config-only
build/bin/taihri run --model build/demo-tiny.taihri --image "$SHARED/fixtures/qwen3vl-tiny/image.png" \
  --fx 500 --cx 160 --cy 112 --keypoints right_shoulder,right_elbow,right_wrist \
  --json build/demo.json --overlay build/demo.png --verbose
cat build/demo.json
echo "demo: wrote build/demo.json and build/demo.png"
