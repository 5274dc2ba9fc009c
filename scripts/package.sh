#!/usr/bin/env bash
# Builds the Debian packages taihri (CLI, libtaihri.so.0, Python module, docs), libtaihri-dev
# (headers, static libraries, CMake and pkg-config files) and taihri-demo (the demo model) for
# amd64 (this machine) and arm64 (the cross build of scripts/test-arm.sh), then checks them with
# scripts/check-packages.sh. Packages land in <build-dir>/packages.
# Usage: scripts/package.sh [build-dir] [arm-build-dir]   (defaults: build-pkg, build-pkg-arm)
# A build folder that exists keeps its options (CI passes build-ci and build-ci-arm, built by
# scripts/test.sh and scripts/test-arm.sh); a new one is configured without tests and benchmarks.
# Environment: TAIHRI_PACKAGE_ARM=0 makes the amd64 packages only.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD="${1:-build-pkg}"
ARM_BUILD="${2:-build-pkg-arm}"
WITH_ARM="${TAIHRI_PACKAGE_ARM:-1}"

phase_start=0
phase() { phase_start=$SECONDS; echo "== package: $1"; }
phase_done() { echo "== package: $1 took $((SECONDS - phase_start)) s"; }

source scripts/debian-root.sh
phase "host packages"
bash scripts/setup.sh
taihri_install_host_packages dpkg-dev mmdebstrap
phase_done "host packages"

# configure DIR ARCH [CMAKE-ARGS...]: the Debian layout (prefix /usr, lib/<multiarch>; CMake
# picks the multiarch folder by itself only in native builds) on top of the folder's options.
configure() {
  local dir="$1" arch="$2"
  shift 2
  local args=(-DCMAKE_INSTALL_PREFIX=/usr "-DCMAKE_INSTALL_LIBDIR=lib/$(taihri_multiarch "$arch")" "$@")
  if [ ! -f "$dir/CMakeCache.txt" ]; then
    args+=(-G Ninja -DCMAKE_BUILD_TYPE=Release -DTAIHRI_WERROR=ON -DTAIHRI_BUILD_TESTS=OFF -DTAIHRI_BUILD_BENCH=OFF)
  fi
  cmake -S . -B "$dir" "${args[@]}" >/dev/null
}

# make_packages DIR: cpack's DEB generator over the install components (cmake/package.cmake).
make_packages() {
  rm -rf "$1/packages"
  (cd "$1" && cpack -G DEB >/dev/null)
  ls "$1"/packages/*.deb
}

# The sonames a program or library needs, sorted, less the dynamic loader (libc6 on either
# architecture, under its own name).
needed() { readelf -d "$1" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | grep -v '^ld-linux' | sort; }

phase "amd64 build and packages in $BUILD"
configure "$BUILD" amd64
ninja -C "$BUILD" -j2
make_packages "$BUILD"
phase_done "amd64 packages"
bash scripts/check-packages.sh amd64 "$BUILD/packages"

if [ "$WITH_ARM" = 0 ]; then
  echo "package: arm64 skipped (TAIHRI_PACKAGE_ARM=0)"
  exit 0
fi

phase "arm64 cross build and packages in $ARM_BUILD"
taihri_arm_sysroot
toolchain=()
if [ ! -f "$ARM_BUILD/CMakeCache.txt" ]; then
  toolchain=(-DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake "-DTAIHRI_SYSROOT=$TAIHRI_ARM_SYSROOT")
fi
configure "$ARM_BUILD" arm64 "${toolchain[@]}"
ninja -C "$ARM_BUILD" -j2 taihri taihri_c
# dpkg-shlibdeps cannot read the arm64 root (it was unpacked without a dpkg database), so the
# arm64 package gets the amd64 package's Depends: the same Debian release names its libraries'
# packages alike on every architecture, provided both builds need the same libraries. The run in
# a root made of those Depends alone (scripts/check-packages.sh) shows that nothing is missing.
for binary in bin/taihri lib/libtaihri.so; do
  if ! diff <(needed "$BUILD/$binary") <(needed "$ARM_BUILD/$binary"); then
    echo "package: $binary needs other libraries on arm64 than on amd64 (diff above); the amd64 Depends do not fit" >&2
    exit 1
  fi
done
depends="$(dpkg-deb -f "$(ls "$BUILD"/packages/taihri_*_amd64.deb)" Depends)"
configure "$ARM_BUILD" arm64 "-DTAIHRI_DEB_DEPENDS=$depends"
ninja -C "$ARM_BUILD" -j2
make_packages "$ARM_BUILD"
phase_done "arm64 packages"
bash scripts/check-packages.sh arm64 "$ARM_BUILD/packages"
echo "package: all packages built and checked"
