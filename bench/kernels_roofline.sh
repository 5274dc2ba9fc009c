#!/usr/bin/env bash
# Runs the kernel benchmarks of `taihri_bench` with one or two binaries, alternating them round by
# round (A, B, A, B, ...), and prints for each benchmark and round the median's time, rate and
# `roofline` (GEMV: kernel GB/s over the interleaved read of the same weights; GEMM: GOP/s over the
# interleaved peak loop of the same threads; docs/kernels.md, "Benchmarks").
#
# Usage: bench/kernels_roofline.sh [options] TAIHRI_BENCH_A [TAIHRI_BENCH_B]
#   TAIHRI_BENCH_A/B  taihri_bench binaries (a build with -DTAIHRI_BUILD_BENCH=ON: build/bin/taihri_bench)
# Options:
#   --filter REGEX     --benchmark_filter (default '(q4|q8)_(gemv|gemm)/.*/threads:2/avx512vnni',
#                      the issue's GEMV/GEMM targets on the AVX-512 VNNI path; '' runs the whole set)
#   --kernels SET      --kernels=core|all (default core)
#   --repetitions R    --benchmark_repetitions (default 3; the median is printed)
#   --rounds N         rounds (default 1; with two binaries each round runs A then B)
#   --out DIR          keep each run's JSON and console output in DIR (default: a temporary folder)
#   -h, --help         this text
# Needs python3.
set -euo pipefail
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

FILTER='(q4|q8)_(gemv|gemm)/.*/threads:2/avx512vnni'
KERNELS=core
REPS=3
ROUNDS=1
OUT=""
positional=()
while (($#)); do
  case "$1" in
    -h | --help) usage; exit 0 ;;
    --filter) FILTER="${2?--filter needs a regex}"; shift 2 ;;
    --kernels) KERNELS="${2:?--kernels needs core or all}"; shift 2 ;;
    --repetitions) REPS="${2:?--repetitions needs a number}"; shift 2 ;;
    --rounds) ROUNDS="${2:?--rounds needs a number}"; shift 2 ;;
    --out) OUT="${2:?--out needs a folder}"; shift 2 ;;
    -*) echo "kernels_roofline: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) positional+=("$1"); shift ;;
  esac
done
if ((${#positional[@]} < 1 || ${#positional[@]} > 2)); then usage >&2; exit 2; fi
case "$KERNELS" in core | all) ;; *) echo "kernels_roofline: --kernels takes core or all" >&2; exit 2 ;; esac
for n in "$REPS" "$ROUNDS"; do
  if ! [[ "$n" =~ ^[1-9][0-9]*$ ]]; then echo "kernels_roofline: --repetitions and --rounds take positive numbers" >&2; exit 2; fi
done
for b in "${positional[@]}"; do
  if [ ! -x "$b" ]; then echo "kernels_roofline: $b is not an executable taihri_bench" >&2; exit 1; fi
done
if ! command -v python3 >/dev/null; then echo "kernels_roofline: python3 is needed for the summary" >&2; exit 1; fi
if [ -z "$OUT" ]; then OUT="$(mktemp -d -t kernels_roofline.XXXXXX)"; fi
mkdir -p "$OUT"

labels=(A B)
echo "kernels_roofline: A = ${positional[0]}${positional[1]:+, B = ${positional[1]}}"
echo "kernels_roofline: --kernels=$KERNELS --benchmark_filter='$FILTER' --benchmark_repetitions=$REPS, $ROUNDS round(s), output in $OUT"
for ((round = 1; round <= ROUNDS; ++round)); do
  for i in "${!positional[@]}"; do
    label="${labels[$i]}"
    echo "kernels_roofline: $(date -u +%H:%M:%S) UTC round $round $label" >&2
    args=(--kernels="$KERNELS" --benchmark_repetitions="$REPS" --benchmark_report_aggregates_only=true
          --benchmark_out="$OUT/$label-$round.json" --benchmark_out_format=json)
    if [ -n "$FILTER" ]; then args+=(--benchmark_filter="$FILTER"); fi
    if ! "${positional[$i]}" "${args[@]}" >"$OUT/$label-$round.txt" 2>&1; then
      echo "kernels_roofline: round $round of $label failed; its output:" >&2
      cat "$OUT/$label-$round.txt" >&2
      exit 1
    fi
    # The rooflines the binary measured at start-up (a record; the ratios use the interleaved ones).
    grep -E '^(read bandwidth|[a-z0-9]+ +(q8_0|q4_0|bf16|f32) )' "$OUT/$label-$round.txt" | sed "s/^/$label $round: /" || true
  done
done

python3 - "$OUT" "$ROUNDS" "${#positional[@]}" <<'EOF'
import json, sys
out, rounds, n = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
labels = ["A", "B"][:n]
rows = {}
order = []
for r in range(1, rounds + 1):
    for l in labels:
        with open(f"{out}/{l}-{r}.json") as fh:
            data = json.load(fh)
        for b in data.get("benchmarks", []):
            if b.get("aggregate_name", "median") != "median":
                continue
            name = b.get("run_name", b["name"])
            if name not in rows:
                rows[name] = {}
                order.append(name)
            rate = next((f"{b[k]:,.1f} {k}" for k in ("GB/s", "GOP/s", "GFLOP/s") if k in b), "-")
            ref = next((f"{b[k]:,.1f}" for k in ("read_GB/s", "peak_GOP/s") if k in b), "-")
            roof = f"{b['roofline']:.3f}" if "roofline" in b else "-"
            rows[name][(r, l)] = f"{b['real_time']:,.1f} {b['time_unit']}, {rate}, of {ref}: {roof}"
if not order:
    sys.exit("kernels_roofline: no benchmark matched the filter")
cols = [(r, l) for r in range(1, rounds + 1) for l in labels]
print("| benchmark | " + " | ".join(f"{l} round {r}" for r, l in cols) + " |")
print("|---|" + "---|" * len(cols))
for name in order:
    print(f"| `{name}` | " + " | ".join(rows[name].get(c, "-") for c in cols) + " |")
EOF
