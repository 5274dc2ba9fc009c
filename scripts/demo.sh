#!/usr/bin/env bash
# Installs what is missing, builds taihri and runs the demo: the demo model shipped in apps/demo (a
# small Qwen3-VL trained here on synthetic close-range images, docs/demo-model.md) answers
# "Shake my right hand." on a 924x693 camera frame (apps/demo/images/frame0.png, f = 976.8 px),
# writes build/demo.json and the overlay build/demo.png, and scores the answer against the
# frame's ground truth with `taihri eval`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_SHARED_DIR="$SHARED" >/dev/null
ninja -C build -j2 taihri
build/bin/taihri inspect apps/demo/taihri-demo-q8.taihri --config-only
# The camera of apps/demo/images/frame0.json.
build/bin/taihri run --model apps/demo/taihri-demo-q8.taihri --image apps/demo/images/frame0.png \
  --fx 976.783 --cx 441.041 --cy 321.067 --prompt "Shake my right hand." \
  --json build/demo.json --overlay build/demo.png --verbose
cat build/demo.json
build/bin/taihri eval --pred build/demo.json --gt apps/demo/images/ground_truth.jsonl
echo "demo: wrote build/demo.json and build/demo.png"
