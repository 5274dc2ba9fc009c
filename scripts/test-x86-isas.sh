#!/usr/bin/env bash
# Runs the native x86-64 tests once per fallback kernel path this CPU supports (TAIHRI_ISA forces
# it), then once on an emulated Haswell (AVX2, no AVX-512) under qemu-x86_64, where the dispatcher
# must pick avx2 by itself. The best path is not forced: the plain native suite already runs it.
#
# For time, the forced runs take the test areas that check the kernel path (TAIHRI_ISA_TEST_AREAS,
# a ctest label regex; scripts/test-selection.sh).
# qemu emulates AVX2 through helper calls, tens of times slower than the host, so the Haswell run
# takes the areas that run kernels in-process (TAIHRI_HASWELL_AREAS): every dispatched kernel against its generic twin, the quantized and
# f32 forward passes and whole Session requests, all on the path the dispatcher picked (about
# 2 minutes; the CLI those tests start runs natively, not under qemu).
# Usage: scripts/test-x86-isas.sh [build-dir]   (the default is ./build; an existing build is reused)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build}"
source scripts/test-selection.sh
AREAS="${TAIHRI_ISA_TEST_AREAS:-$TAIHRI_KERNEL_PATH_AREAS}"
HASWELL_AREAS="${TAIHRI_HASWELL_AREAS:-kernels quant forward session}"
HASWELL_TEST_TIMEOUT="${TAIHRI_HASWELL_TEST_TIMEOUT:-600}"

phase_start=0
phase() { phase_start=$SECONDS; echo "== test-x86-isas: $1"; }
phase_done() { echo "== test-x86-isas: $1 took $((SECONDS - phase_start)) s"; }

if [ "$(uname -m)" != "x86_64" ]; then
  echo "test-x86-isas: not an x86-64 machine, nothing to do"
  exit 0
fi

phase "native build in $BUILD"
bash scripts/setup.sh
if ! dpkg-query -W -f='${Status}' qemu-user 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends qemu-user
fi
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_WERROR=ON -DTAIHRI_SHARED_DIR="$SHARED"
fi
ninja -C "$BUILD" -j2
phase_done "native build"

native_report="$("$BUILD/bin/taihri" cpu)"
echo "$native_report"
supported="$(sed -n 's/^supported isas: //p' <<<"$native_report")"
best="$(sed -n 's/^best isa: //p' <<<"$native_report")"

# The demo model's held-out test: a slice of its images per forced path (all of them natively).
export TAIHRI_DEMO_TEST_IMAGES="${TAIHRI_DEMO_TEST_IMAGES:-40}"
failed=()
for isa in $supported; do
  [ "$isa" = "$best" ] && continue
  phase "ctest with TAIHRI_ISA=$isa"
  TAIHRI_ISA="$isa" "$BUILD/bin/taihri" cpu | sed -n '/^kernels:/,$p'
  if ! TAIHRI_ISA="$isa" ctest --test-dir "$BUILD" --output-on-failure -j2 -L "$AREAS" -E "$TAIHRI_OTHER_PATH_EXCLUDE" --no-tests=error; then
    failed+=("$isa")
  fi
  phase_done "TAIHRI_ISA=$isa"
done

phase "qemu-x86_64 -cpu Haswell"
# TCG warns about Haswell features it leaves out (TSX, x2apic, ...); none of them is used here.
export QEMU_CPU=Haswell
if ! qemu-x86_64 /bin/true 2>/dev/null; then
  echo "test-x86-isas: qemu-x86_64 cannot run programs on this machine" >&2
  exit 1
fi
haswell_report="$(qemu-x86_64 "$BUILD/bin/taihri" cpu 2>/dev/null)"
echo "$haswell_report"
if ! grep -qx "best isa: avx2" <<<"$haswell_report" || ! grep -q "^kernels: isa avx2 " <<<"$haswell_report"; then
  echo "test-x86-isas: on Haswell the dispatcher should pick avx2" >&2
  failed+=("Haswell (dispatch)")
fi
for area in $HASWELL_AREAS; do
  prog="$BUILD/bin/taihri_${area}_tests"
  echo "-- $(basename "$prog") under -cpu Haswell"
  if ! timeout "$HASWELL_TEST_TIMEOUT" qemu-x86_64 "$prog" 2> >(grep -v "TCG doesn't support requested feature" >&2) |
       grep -E '^\[  (PASSED|FAILED) |^\[==========\] .* ran'; then
    failed+=("Haswell $(basename "$prog")")
  fi
done
unset QEMU_CPU
phase_done "Haswell"

if ((${#failed[@]})); then
  echo "test-x86-isas: failed: ${failed[*]}" >&2
  exit 1
fi
echo "test-x86-isas: the forced runs and the Haswell run passed"
