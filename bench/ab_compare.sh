#!/usr/bin/env bash
# Runs `taihri bench` on one model file with one or two taihri binaries, alternating them run by
# run (A, B, A, B, ...), so both see the same minutes of a shared host; prints every run's figures
# and each binary's medians.
#
# Usage: bench/ab_compare.sh [options] MODEL TAIHRI_A [TAIHRI_B] [-- BENCH_FLAGS...]
#   MODEL        a .taihri file (bench/make_models.sh writes the ones in bench/results/)
#   TAIHRI_A/B   taihri binaries (e.g. a build of the commit before, and this one); with only A,
#                it runs RUNS times on its own. A and B may be the same binary (with --model-b or
#                --flags-b, to compare two files or two flag sets).
#   BENCH_FLAGS  passed to every `taihri bench` (default: --threads 2)
# Options:
#   --runs N        pairs of runs (default 3)
#   --out DIR       keep each run's JSON report and log in DIR (default: a fresh temporary folder,
#                   printed at the end)
#   --model-b FILE  B runs on FILE instead of MODEL
#   --flags-a STR   extra `taihri bench` flags for A only, split on spaces (e.g. '--kv-cache f32')
#   --flags-b STR   the same for B
#   -h, --help      this text
#
# Per run it prints load_ms, vision_ms (first request in brackets), prefill and decode tok/s,
# the decode share of the roofline against the reads alternated with the decode steps
# (decode_roofline_share; binaries from before that figure print "-") and against the best-of-4
# read after the decode (read_bw_best_gbs; for older binaries their own decode_roofline_tok_s,
# which was that read), peak RSS over file + KV cache, the vision and prefill shares of the peak
# measured in the same run (binaries from before those keys print "-"), and with --answers the three-joint
# request time (jump-forward + sparse head). Needs python3.
set -euo pipefail
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

RUNS=3
OUT=""
MODEL_B=""
FLAGS_A=""
FLAGS_B=""
positional=()
while (($#)); do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --runs) RUNS="${2:?--runs needs a number}"; shift 2 ;;
    --out) OUT="${2:?--out needs a folder}"; shift 2 ;;
    --model-b) MODEL_B="${2:?--model-b needs a file}"; shift 2 ;;
    --flags-a) FLAGS_A="${2?--flags-a needs flags}"; shift 2 ;;
    --flags-b) FLAGS_B="${2?--flags-b needs flags}"; shift 2 ;;
    --) shift; break ;;
    -*) echo "ab_compare: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) positional+=("$1"); shift ;;
  esac
done
BENCH_FLAGS=("$@")
if ((${#BENCH_FLAGS[@]} == 0)); then BENCH_FLAGS=(--threads 2); fi
if ((${#positional[@]} < 2 || ${#positional[@]} > 3)); then usage >&2; exit 2; fi
if ! [[ "$RUNS" =~ ^[1-9][0-9]*$ ]]; then echo "ab_compare: --runs must be a positive number" >&2; exit 2; fi
MODEL="${positional[0]}"
BIN_A="${positional[1]}"
BIN_B="${positional[2]:-}"
MODEL_B="${MODEL_B:-$MODEL}"
for f in "$MODEL" "$MODEL_B"; do
  if [ ! -f "$f" ]; then echo "ab_compare: no model file at $f (bench/make_models.sh writes them)" >&2; exit 1; fi
done
for b in "$BIN_A" ${BIN_B:+"$BIN_B"}; do
  if [ ! -x "$b" ]; then echo "ab_compare: $b is not an executable taihri binary" >&2; exit 1; fi
done
if ! command -v python3 >/dev/null; then echo "ab_compare: python3 is needed for the summary" >&2; exit 1; fi
if [ -z "$OUT" ]; then OUT="$(mktemp -d -t ab_compare.XXXXXX)"; fi
mkdir -p "$OUT"

read -r -a extra_a <<<"$FLAGS_A"
read -r -a extra_b <<<"$FLAGS_B"
echo "ab_compare: A = $BIN_A on $MODEL ${FLAGS_A:+($FLAGS_A)}"
if [ -n "$BIN_B" ]; then echo "ab_compare: B = $BIN_B on $MODEL_B ${FLAGS_B:+($FLAGS_B)}"; fi
echo "ab_compare: taihri bench ${BENCH_FLAGS[*]}, $RUNS run(s) each, reports in $OUT"

one_run() {  # label run binary model extra-flags...
  local label="$1" run="$2" bin="$3" model="$4"
  shift 4
  echo "ab_compare: $(date -u +%H:%M:%S) UTC run $run $label" >&2
  # --json FILE: binaries before and after bench printed a table on stdout both write the report there.
  if ! "$bin" bench --model "$model" "${BENCH_FLAGS[@]}" "$@" --json "$OUT/$label-$run.json" >"$OUT/$label-$run.log" 2>&1; then
    echo "ab_compare: run $run of $label failed; its log:" >&2
    cat "$OUT/$label-$run.log" >&2
    exit 1
  fi
}
for ((run = 1; run <= RUNS; ++run)); do
  one_run A "$run" "$BIN_A" "$MODEL" ${extra_a[@]+"${extra_a[@]}"}
  if [ -n "$BIN_B" ]; then one_run B "$run" "$BIN_B" "$MODEL_B" ${extra_b[@]+"${extra_b[@]}"}; fi
done

python3 - "$OUT" "$RUNS" ${BIN_B:+B} <<'EOF'
import json, statistics, sys
out, runs, labels = sys.argv[1], int(sys.argv[2]), ["A"] + sys.argv[3:]

def figures(r):
    f = {"load_ms": r.get("load_ms"), "vision_ms": r.get("vision_ms") if r.get("image_tokens") else None,
         "vision_first_ms": r.get("vision_first_ms") if r.get("image_tokens") else None,
         "prefill_tok_s": r.get("prefill_tok_s"), "decode_tok_s": r.get("decode_tok_s"),
         "share_alternated": r.get("decode_roofline_share")}
    if "read_bw_best_gbs" in r and r.get("decode_weight_mb"):
        f["share_best"] = r["decode_tok_s"] / (r["read_bw_best_gbs"] * 1e3 / r["decode_weight_mb"])
    elif r.get("decode_roofline_tok_s"):
        f["share_best"] = r["decode_tok_s"] / r["decode_roofline_tok_s"]
    else:
        f["share_best"] = None
    if r.get("file_mb") and "kv_cache_mb" in r:
        f["rss_ratio"] = r["peak_rss_mb"] / (r["file_mb"] + r["kv_cache_mb"])
    else:
        f["rss_ratio"] = None
    f["vision_peak"] = r.get("vision_peak_share") if r.get("image_tokens") else None
    f["prefill_peak"] = r.get("prefill_peak_share")
    f["answer3_ms"] = None
    for row in r.get("answers", []):
        if row.get("joints") == 3 and row.get("mode") == "jump_forward+sparse_head":
            f["answer3_ms"] = row["request_ms"]
    return f

cols = [("load_ms", "load ms", 1), ("vision_ms", "vision ms", 0), ("vision_first_ms", "(first)", 0),
        ("prefill_tok_s", "prefill tok/s", 1), ("decode_tok_s", "decode tok/s", 1),
        ("share_alternated", "share alt", 3), ("share_best", "share best4", 3),
        ("rss_ratio", "rss/(file+kv)", 3), ("vision_peak", "vision peak", 3), ("prefill_peak", "prefill peak", 3),
        ("answer3_ms", "3 joints ms", 0)]

def cell(v, digits):
    return "-" if v is None else f"{v:,.{digits}f}"

print("| binary | run | " + " | ".join(c[1] for c in cols) + " |")
print("|---|---|" + "---|" * len(cols))
per_label = {l: [] for l in labels}
for run in range(1, runs + 1):
    for l in labels:
        with open(f"{out}/{l}-{run}.json") as fh:
            f = figures(json.load(fh))
        per_label[l].append(f)
        print(f"| {l} | {run} | " + " | ".join(cell(f[c[0]], c[2]) for c in cols) + " |")
for l in labels:
    med = []
    for key, _, digits in cols:
        vals = [f[key] for f in per_label[l] if f[key] is not None]
        med.append(cell(statistics.median(vals), digits) if vals else "-")
    print(f"| {l} | median | " + " | ".join(med) + " |")
EOF
echo "ab_compare: reports in $OUT"
