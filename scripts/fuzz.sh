#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ with clang-14 (-fsanitize=fuzzer,address,undefined) in
# their own build folder and runs each for SECONDS on a scratch copy of its seed corpus
# (fuzz/corpus/<target>) with its dictionary (fuzz/<target>.dict) when there is one. Prints a
# table of executions, exec/s and coverage per target; exits 1 when any target crashed, naming
# the reproducer. Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (docs/fuzzing.md)
# Environment: TAIHRI_FUZZ_SEED=N fixes libFuzzer's seed (.ci/run: 1); TAIHRI_FUZZ_BUILD the build folder.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET="${1:-30}"
shift || true
BUILD="${TAIHRI_FUZZ_BUILD:-build-fuzz}"
bash scripts/setup.sh
SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
  -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DTAIHRI_BUILD_FUZZ=ON \
  -DTAIHRI_BUILD_TESTS=OFF -DTAIHRI_BUILD_BENCH=OFF -DTAIHRI_SANITIZE=address,undefined \
  -DTAIHRI_WERROR=ON -DTAIHRI_SHARED_DIR="$SHARED" >/dev/null
ninja -C "$BUILD" -j2 fuzz_targets

targets=("$@")
if ((${#targets[@]} == 0)); then
  for source in fuzz/*_fuzzer.cpp; do targets+=("$(basename "$source" .cpp)"); done
fi
# A scratch copy of each corpus, so the run's new inputs do not land in the repository;
# reproducers of crashes are kept in the build folder.
runs="$BUILD/fuzz-runs"
rm -rf "$runs" && mkdir -p "$runs"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
failed=0
rows=()
for target in "${targets[@]}"; do
  work="$runs/$target"
  mkdir -p "$work/corpus" "$work/artifacts"
  if [ -d "fuzz/corpus/$target" ]; then cp -r "fuzz/corpus/$target/." "$work/corpus/"; fi
  args=("$work/corpus" -max_total_time="$SECONDS_PER_TARGET" -rss_limit_mb=2560 -timeout=25
        -print_final_stats=1 -artifact_prefix="$work/artifacts/")
  if [ -f "fuzz/$target.dict" ]; then args+=(-dict="fuzz/$target.dict"); fi
  if [ -n "${TAIHRI_FUZZ_SEED:-}" ]; then args+=(-seed="$TAIHRI_FUZZ_SEED"); fi
  status=0
  "$BUILD/fuzz/$target" "${args[@]}" >"$work/log" 2>&1 || status=$?
  stat() { sed -n "s/^stat::$1: *//p" "$work/log" | tail -1; }
  executions="$(stat number_of_executed_units)"
  exec_per_s="$(stat average_exec_per_sec)"
  # The last status line's coverage: "cov: N ft: M".
  cov="$(grep -Eo 'cov: [0-9]+ ft: [0-9]+' "$work/log" | tail -1 | sed 's/cov: \([0-9]*\) ft: \([0-9]*\)/\1 \2/')"
  crash="-"
  if ((status != 0)); then
    failed=1
    crash="$(ls "$work/artifacts" | head -1)"
    crash="${crash:+$work/artifacts/$crash}"
    crash="${crash:-exit $status, see $work/log}"
  fi
  rows+=("$(printf '%-32s %12s %9s %8s %9s  %s' "$target" "${executions:-?}" "${exec_per_s:-?}" \
            "${cov% *}" "${cov#* }" "$crash")")
  echo "fuzz.sh: $target done (${SECONDS_PER_TARGET} s)" >&2
done
printf '%-32s %12s %9s %8s %9s  %s\n' target executions exec/s cov features crash
printf '%s\n' "${rows[@]}"
if ((failed)); then
  echo "fuzz.sh: a target crashed; the reproducer is named above (run it: $BUILD/fuzz/TARGET FILE)" >&2
  exit 1
fi
