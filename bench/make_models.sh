#!/usr/bin/env bash
# Writes the random full-size model files the benchmarks run on (`taihri make-random`) into DIR.
#
# Usage: bench/make_models.sh DIR [NAME...]
#   NAME is <preset>-<weights>[-taihri]: preset 2b, 4b or tiny (qwen3vl-2b, qwen3vl-4b, tiny),
#   weights f32, bf16, q8, q4 or q4_0, and -taihri for the TAIHRI vocabulary
#   (tokenizer_taihri.json of the shared folder; otherwise the stock Qwen3 tokenizer.json).
#   The default names are 2b-q4, 2b-q4-taihri and 4b-q4: the files of the figures in
#   bench/results/ (the -taihri one for the whole requests of `taihri bench --answers`).
#   Each becomes DIR/NAME.taihri; a file that exists is kept (FORCE=1 rewrites it).
# Environment: TAIHRI (the taihri binary, default build/bin/taihri), TAIHRI_SHARED_DIR (default
# ../shared beside the repository), SEED (make-random's --seed, default 1).
#
# A file written moments ago sits in the page cache in 4 KiB folios and stays mapped through
# 4 KiB pages until evicted, however the runtime maps it (docs/performance.md, "Huge-page
# weights"). So each file is flushed, dropped from the page cache (dd iflag=nocache) and read
# once through taihri's own mapping (a one-token `taihri bench` over an image), which caches it
# in 2 MiB folios where the filesystem has them (ext4, xfs).
set -euo pipefail
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then usage; exit 0; fi
if [ $# -lt 1 ]; then usage >&2; exit 2; fi
mkdir -p "$1"
DIR="$(cd "$1" && pwd)"  # before the cd below: DIR is relative to the caller's folder
shift
# TAIHRI and TAIHRI_SHARED_DIR given relative to the caller's folder, too.
if [ -n "${TAIHRI:-}" ] && [[ "$TAIHRI" != /* ]]; then TAIHRI="$(pwd)/$TAIHRI"; fi
if [ -n "${TAIHRI_SHARED_DIR:-}" ] && [[ "$TAIHRI_SHARED_DIR" != /* ]]; then TAIHRI_SHARED_DIR="$(pwd)/$TAIHRI_SHARED_DIR"; fi
cd "$(dirname "$0")/.."
NAMES=("$@")
if ((${#NAMES[@]} == 0)); then NAMES=(2b-q4 2b-q4-taihri 4b-q4); fi
TAIHRI="${TAIHRI:-build/bin/taihri}"
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
SEED="${SEED:-1}"
if [ ! -x "$TAIHRI" ]; then
  echo "make_models: no taihri binary at $TAIHRI (build it, or set TAIHRI)" >&2
  exit 1
fi
for name in "${NAMES[@]}"; do
  IFS=- read -r preset weights vocab extra <<<"$name"
  case "$preset" in
    2b) preset_flag=qwen3vl-2b ;;
    4b) preset_flag=qwen3vl-4b ;;
    tiny) preset_flag=tiny ;;
    *) echo "make_models: '$name': the preset must be 2b, 4b or tiny" >&2; exit 2 ;;
  esac
  case "$weights" in
    f32 | bf16 | q8 | q4 | q4_0) ;;
    *) echo "make_models: '$name': the weights must be f32, bf16, q8, q4 or q4_0" >&2; exit 2 ;;
  esac
  case "$vocab" in
    "") tokenizer="$SHARED/tokenizer/tokenizer.json" ;;
    taihri) tokenizer="$SHARED/tokenizer/tokenizer_taihri.json" ;;
    *) echo "make_models: '$name': only '-taihri' may follow the weights" >&2; exit 2 ;;
  esac
  if [ -n "$extra" ]; then echo "make_models: '$name' has too many parts" >&2; exit 2; fi
  if [ ! -f "$tokenizer" ]; then
    echo "make_models: no tokenizer at $tokenizer (set TAIHRI_SHARED_DIR)" >&2
    exit 1
  fi

  file="$DIR/$name.taihri"
  if [ -f "$file" ] && [ "${FORCE:-0}" != 1 ]; then
    echo "make_models: keeping $file"
  else
    "$TAIHRI" make-random --preset "$preset_flag" --weights "$weights" --tokenizer "$tokenizer" \
      --seed "$SEED" --out "$file"
  fi
  sync "$file"
  dd if="$file" iflag=nocache count=0 status=none
  "$TAIHRI" bench --model "$file" --image-size 448x448 --prompt-tokens 1 --gen-tokens 1 >/dev/null
  echo "make_models: $file ready"
done
