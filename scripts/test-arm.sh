#!/usr/bin/env bash
# Cross-builds taihri.cpp for plain armv8-a and runs the ctest suite under qemu-aarch64 three
# times, once per emulated core: max (i8mm, dotprod), cortex-a76 (dotprod, no i8mm) and cortex-a53
# (NEON only). Each run first prints the CPU features and kernel paths `taihri cpu` sees, which
# must be that core's features and best path (i8mm, dotprod, neon); an illegal instruction (a
# kernel chosen for a feature the core lacks) fails that run. The first core takes the whole
# suite but the serve soak; the others take the areas that check the kernel path the core selects
# (scripts/test-selection.sh).
#
# Installs the cross compiler, qemu-user and mmdebstrap when missing, and keeps the arm64 root with
# the target's libraries in a cache outside the repository, rebuilt only when its package list
# changes. Usage: scripts/test-arm.sh [build-dir]   (the default build dir is ./build-arm)
# Environment: TAIHRI_ARM_CPUS="max cortex-a76 cortex-a53" (the cores to run on),
# TAIHRI_ARM_TEST_TIMEOUT=180 (seconds per test under qemu).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build-arm}"
CPUS=(${TAIHRI_ARM_CPUS:-max cortex-a76 cortex-a53})
TEST_TIMEOUT="${TAIHRI_ARM_TEST_TIMEOUT:-180}"

phase_start=0
phase() { phase_start=$SECONDS; echo "== test-arm: $1"; }
phase_done() { echo "== test-arm: $1 took $((SECONDS - phase_start)) s"; }

# The cross compiler, qemu-user, mmdebstrap and the arm64 root with the target's libraries
# (scripts/debian-root.sh).
source scripts/debian-root.sh
source scripts/test-selection.sh
phase "host packages and the arm64 root"
bash scripts/setup.sh
taihri_arm_sysroot
SYSROOT="$TAIHRI_ARM_SYSROOT"
phase_done "host packages and the arm64 root"

SHARED="${TAIHRI_SHARED_DIR:-$(pwd)/../shared}"
if [ ! -d "$SHARED/fixtures" ]; then
  echo "test-arm: the shared reference folder is missing at $SHARED (set TAIHRI_SHARED_DIR)" >&2
  exit 1
fi
SHARED="$(realpath "$SHARED")"

phase "cross build in $BUILD"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake \
  -DTAIHRI_SYSROOT="$SYSROOT" -DCMAKE_BUILD_TYPE=Release -DTAIHRI_WERROR=ON -DTAIHRI_SHARED_DIR="$SHARED"
ninja -C "$BUILD" -j2
phase_done "cross build"

# qemu -L looks a path up in the root first and silently falls back to the host's, so check that
# the dynamic loader finds every library of every program inside the root (or, for the project's
# own shared library, inside the build).
phase "library check"
build_abs="$(realpath "$BUILD")"
for prog in "$BUILD"/bin/*; do
  [ -x "$prog" ] && [ -f "$prog" ] || continue
  readelf -h "$prog" 2>/dev/null | grep -q "Machine: *AArch64" || continue
  listing="$(qemu-aarch64 -L "$SYSROOT" "$SYSROOT/lib/ld-linux-aarch64.so.1" --list "$prog")"
  if grep -q "not found" <<<"$listing"; then
    echo "test-arm: $prog: libraries missing from the arm64 root:" >&2
    grep "not found" <<<"$listing" >&2
    exit 1
  fi
  while read -r lib; do
    # The loader itself is listed by the host path it was started from.
    if [[ "$lib" != "$SYSROOT"/* && "$lib" != "$build_abs"/* && ! -e "$SYSROOT$lib" ]]; then
      echo "test-arm: $prog loads $lib from outside the arm64 root" >&2
      exit 1
    fi
  done < <(sed -n 's/.*=> \(\/[^ ]*\) (0x.*/\1/p' <<<"$listing")
done
phase_done "library check"

# What `taihri cpu` must report on each emulated core (qemu exposes exactly these features),
# lowest to highest.
expected_features() {
  case "$1" in
    max) echo "neon dotprod i8mm" ;;
    cortex-a76 | neoverse-n1) echo "neon dotprod" ;;
    cortex-a53 | cortex-a72) echo "neon" ;;
    *) echo "" ;;
  esac
}

# The demo model's held-out test runs 2,400 requests natively; emulated, a slice of the images
# shows that each ARM path reads the model right. Emulation costs about 10 s per image for q8
# and 28 s for f32 on cortex-a53 (with the other core busy), and 12 images overran the
# timeout in CI, so 3 images (the test has its own 600 s timeout, tests/CMakeLists.txt).
export TAIHRI_DEMO_TEST_IMAGES="${TAIHRI_DEMO_TEST_IMAGES:-3}"
failed=()
for cpu in "${CPUS[@]}"; do
  phase "ctest under qemu-aarch64 -cpu $cpu"
  export QEMU_CPU="$cpu"
  if ! report="$(qemu-aarch64 -L "$SYSROOT" "$BUILD/bin/taihri" cpu)"; then
    failed+=("$cpu (taihri cpu)")
  fi
  echo "$report"
  want="$(expected_features "$cpu")"
  if [ -n "$want" ] && ! grep -qx "cpu features: $want" <<<"$report"; then
    echo "test-arm: -cpu $cpu should report 'cpu features: $want'" >&2
    failed+=("$cpu (features)")
  fi
  # The dispatcher must pick the highest of those features by itself (the last one listed).
  best="${want##* }"
  if [ -n "$best" ] && ! grep -qx "best isa: $best" <<<"$report"; then
    echo "test-arm: -cpu $cpu should pick 'best isa: $best'" >&2
    failed+=("$cpu (dispatch)")
  fi
  selection=(-E "$TAIHRI_SOAK_TESTS")
  if [ "$cpu" != "${CPUS[0]}" ]; then selection=(-L "$TAIHRI_KERNEL_PATH_AREAS" -E "$TAIHRI_OTHER_PATH_EXCLUDE"); fi
  if ! ctest --test-dir "$BUILD" --output-on-failure -j2 --timeout "$TEST_TIMEOUT" "${selection[@]}"; then
    failed+=("$cpu")
  fi
  unset QEMU_CPU
  phase_done "ctest under -cpu $cpu"
done

if ((${#failed[@]})); then
  echo "test-arm: failed under: ${failed[*]}" >&2
  exit 1
fi
echo "test-arm: all ${#CPUS[@]} qemu-aarch64 runs passed (${CPUS[*]})"
