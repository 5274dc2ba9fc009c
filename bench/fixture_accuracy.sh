#!/usr/bin/env bash
# The accuracy of each weight scheme on the tiny golden fixture: `taihri verify-fixture` on the
# f32 reference (every stage against transformers' outputs), then the last logits' cosine and
# the prompt's top-1 agreement of q8, q4 and q4_0, each with the f16 and the f32 KV cache.
# verify-fixture exits 1 when a target is missed (q8's 98% top-1 is, by design of the fixture:
# docs/performance.md, "Accuracy"); this script reports every line and exits 0 if all ran.
#
# Usage: bench/fixture_accuracy.sh [TAIHRI]
#   TAIHRI  the taihri binary (default build/bin/taihri of this checkout)
# Environment: TAIHRI_SHARED_DIR (the shared folder, default ../shared beside the repository);
# the fixture is $TAIHRI_SHARED_DIR/fixtures/qwen3vl-tiny.
set -euo pipefail
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then usage; exit 0; fi
if (($# > 1)); then usage >&2; exit 2; fi
root="$(cd "$(dirname "$0")/.." && pwd)"
TAIHRI="${1:-$root/build/bin/taihri}"
SHARED="${TAIHRI_SHARED_DIR:-$root/../shared}"
FIXTURE="$SHARED/fixtures/qwen3vl-tiny"
if [ ! -x "$TAIHRI" ]; then echo "fixture_accuracy: no taihri binary at $TAIHRI" >&2; exit 1; fi
if [ ! -d "$FIXTURE" ]; then echo "fixture_accuracy: no fixture at $FIXTURE (set TAIHRI_SHARED_DIR)" >&2; exit 1; fi

status=0
report="$("$TAIHRI" verify-fixture "$FIXTURE" 2>&1)" || status=$?
if ((status > 1)); then echo "$report" >&2; exit 1; fi
echo "f32: $(tail -n 1 <<<"$report")"
# Any stage outside its tolerance, by name.
grep -E ' FAIL( |$)' <<<"$report" || true
for weights in q8 q4 q4_0; do
  for kv in f16 f32; do
    status=0
    line="$("$TAIHRI" verify-fixture "$FIXTURE" --weights "$weights" --kv-cache "$kv" 2>&1)" || status=$?
    if ((status > 1)); then echo "$line" >&2; exit 1; fi
    echo "$line"
  done
done
