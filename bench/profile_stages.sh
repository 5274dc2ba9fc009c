#!/usr/bin/env bash
# The stage profile of the vision encoder and the prefill (docs/performance.md, "Where the
# vision encoder and the prefill spend their time"): `taihri bench --profile` at TAIHRI's own
# frame (a 640x480 camera at f = 600 after focal unification: 3,300 patches, 825 image tokens)
# and at 448x448, printing each stage's time, share, operations, rate against the peak measured
# in the same run, and the threads working in it.
#
# Usage: bench/profile_stages.sh MODEL [TAIHRI] [-- BENCH_FLAGS...]
#   MODEL        a .taihri file (bench/make_models.sh writes 2b-q4-taihri, the figures' model)
#   TAIHRI       the taihri binary (default build/bin/taihri)
#   BENCH_FLAGS  passed to every `taihri bench` (default: --threads 2)
set -euo pipefail
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then usage; exit 0; fi
if [ $# -lt 1 ]; then usage >&2; exit 2; fi
MODEL="$1"
shift
TAIHRI="build/bin/taihri"
if [ $# -gt 0 ] && [ "$1" != "--" ]; then TAIHRI="$1"; shift; fi
if [ "${1:-}" = "--" ]; then shift; fi
BENCH_FLAGS=("$@")
if ((${#BENCH_FLAGS[@]} == 0)); then BENCH_FLAGS=(--threads 2); fi
if [ ! -f "$MODEL" ]; then echo "profile_stages: no model file at $MODEL (bench/make_models.sh writes them)" >&2; exit 1; fi
if [ ! -x "$TAIHRI" ]; then echo "profile_stages: no taihri binary at $TAIHRI (build it, or name it)" >&2; exit 1; fi

for frame in "--camera 640x480 --fx 600" "--image-size 448x448"; do
  read -r -a frame_flags <<<"$frame"
  echo "## taihri bench $frame ${BENCH_FLAGS[*]} --profile ($(date -u +%H:%M) UTC, load $(cut -d' ' -f1 /proc/loadavg))"
  echo
  "$TAIHRI" bench --model "$MODEL" "${frame_flags[@]}" "${BENCH_FLAGS[@]}" --profile
  echo
done
