#!/usr/bin/env bash
# The speed figures of issue #6 (vision, prefill, decode and its roofline share, whole requests,
# peak memory) on the random full-size models of bench/make_models.sh: each case is one
# bench/ab_compare.sh call, so with two binaries every figure runs the old binary, then the new
# one, before the next case starts.
#
# Usage: bench/issue6_targets.sh [options] MODELS_DIR NEW_TAIHRI [OLD_TAIHRI]
#   MODELS_DIR  the folder bench/make_models.sh wrote (2b-q4, 2b-q4-taihri and 4b-q4 .taihri)
#   NEW_TAIHRI  the taihri binary under test; OLD_TAIHRI the one to alternate it with (printed
#               as A, the new one as B); with one binary, each case runs on it alone. The
#               text-only cases pass --no-image, which bench has had since its default became
#               a real 448x448 request: both binaries must be from then on.
# Options:
#   --cases LIST  comma-separated MODEL:SHAPE cases (default: "targets" below)
#   --threads T   --threads of every run (default 2, the figures in bench/results/)
#   --out DIR     keep the reports in DIR/<case>/ (default: a fresh temporary folder)
#   --list        print the cases and their `taihri bench` flags
#   -h, --help    this text
#
# A case is MODEL:SHAPE, MODEL a bench/make_models.sh name (the file MODELS_DIR/MODEL.taihri) and
# SHAPE one of (runs per binary in brackets where not 1):
#   448        --image-size 448x448 --prompt-tokens 16 --gen-tokens 64
#   640x480    --image-size 640x480 --prompt-tokens 16 --gen-tokens 64 (300 + 16 tokens)
#   frame      --camera 640x480 --fx 600 --prompt-tokens 16 --gen-tokens 64 (the TAIHRI frame of a
#              640x480 camera with f = 600: 3,300 patches, 825 image tokens, 841 prefilled)
#   p512       --no-image --prompt-tokens 512 --gen-tokens 64
#   p200       --no-image --prompt-tokens 200 --gen-tokens 128 (2 runs)
#   answers    --image-size 448x448 --prompt-tokens 16 --gen-tokens 64 --answers (whole three- and
#              six-joint requests per decoder mode)
#   448-p512   --image-size 448x448 --prompt-tokens 512 --gen-tokens 64 (sessions 2-3)
#   img40      --image-size 448x448 --prompt-tokens 16 --gen-tokens 40 (session 1)
#   p512-32    --no-image --prompt-tokens 512 --gen-tokens 32 (session 1)
#   load       --no-image --prompt-tokens 1 --gen-tokens 1 (4 runs; for load_ms)
# The default, "targets": 2b-q4:448, 2b-q4:640x480, 2b-q4:frame, 2b-q4:p512, 2b-q4:p200,
# 2b-q4-taihri:answers, 4b-q4:640x480, 4b-q4:p200, 4b-q4:p512.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

TARGETS=2b-q4:448,2b-q4:640x480,2b-q4:frame,2b-q4:p512,2b-q4:p200,2b-q4-taihri:answers,4b-q4:640x480,4b-q4:p200,4b-q4:p512
SHAPES="448 640x480 frame p512 p200 answers 448-p512 img40 p512-32 load"
# shape -> "runs flags..."
shape_spec() {
  case "$1" in
    448) echo "1 --image-size 448x448 --prompt-tokens 16 --gen-tokens 64" ;;
    640x480) echo "1 --image-size 640x480 --prompt-tokens 16 --gen-tokens 64" ;;
    frame) echo "1 --camera 640x480 --fx 600 --prompt-tokens 16 --gen-tokens 64" ;;
    p512) echo "1 --no-image --prompt-tokens 512 --gen-tokens 64" ;;
    p200) echo "2 --no-image --prompt-tokens 200 --gen-tokens 128" ;;
    answers) echo "1 --image-size 448x448 --prompt-tokens 16 --gen-tokens 64 --answers" ;;
    448-p512) echo "1 --image-size 448x448 --prompt-tokens 512 --gen-tokens 64" ;;
    img40) echo "1 --image-size 448x448 --prompt-tokens 16 --gen-tokens 40" ;;
    p512-32) echo "1 --no-image --prompt-tokens 512 --gen-tokens 32" ;;
    load) echo "4 --no-image --prompt-tokens 1 --gen-tokens 1" ;;
    *) return 1 ;;
  esac
}
# case -> "model runs flags..."
case_spec() {
  local model="${1%%:*}" shape="${1#*:}"
  if [ "$model" = "$1" ] || [ -z "$model" ]; then return 1; fi
  local spec
  spec="$(shape_spec "$shape")" || return 1
  echo "$model $spec"
}

CASES="$TARGETS"
THREADS=2
OUT=""
positional=()
while (($#)); do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --cases) CASES="${2:?--cases needs a list}"; shift 2 ;;
    --threads) THREADS="${2:?--threads needs a number}"; shift 2 ;;
    --out) OUT="${2:?--out needs a folder}"; shift 2 ;;
    --list)
      for shape in $SHAPES; do
        read -r runs flags <<<"$(shape_spec "$shape")"
        echo "MODEL:$shape: $runs run(s) per binary of taihri bench --model MODELS_DIR/MODEL.taihri $flags --threads $THREADS"
      done
      echo "targets: $TARGETS"
      exit 0 ;;
    -*) echo "issue6_targets: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) positional+=("$1"); shift ;;
  esac
done
if ((${#positional[@]} < 2 || ${#positional[@]} > 3)); then usage >&2; exit 2; fi
MODELS="${positional[0]}"
NEW="${positional[1]}"
OLD="${positional[2]:-}"
if [ -z "$OUT" ]; then OUT="$(mktemp -d -t issue6_targets.XXXXXX)"; fi

IFS=, read -r -a names <<<"$CASES"
for n in "${names[@]}"; do  # check every case and file before the first long run
  if ! spec="$(case_spec "$n")"; then
    echo "issue6_targets: '$n' is not MODEL:SHAPE with a known shape (see --list)" >&2
    exit 2
  fi
  read -r model _ <<<"$spec"
  if [ ! -f "$MODELS/$model.taihri" ]; then
    echo "issue6_targets: $MODELS/$model.taihri is missing (bench/make_models.sh $MODELS)" >&2
    exit 1
  fi
done

binaries=("$NEW")
if [ -n "$OLD" ]; then binaries=("$OLD" "$NEW"); echo "issue6_targets: A = old = $OLD, B = new = $NEW"; fi
for n in "${names[@]}"; do
  read -r model runs flags <<<"$(case_spec "$n")"
  read -r -a flag_list <<<"$flags"
  echo
  echo "## $n: $model.taihri, taihri bench $flags --threads $THREADS"
  "$here/ab_compare.sh" --runs "$runs" --out "$OUT/${n//:/_}" "$MODELS/$model.taihri" "${binaries[@]}" -- \
    "${flag_list[@]}" --threads "$THREADS"
done
echo
echo "issue6_targets: reports in $OUT"
