#!/usr/bin/env bash
# Installs what taihri.cpp needs on Debian 12 (bookworm); does nothing when all is present.
# xsimd comes from Debian trixie (13.x, header-only): bookworm's 8.1 lacks the XCR0 check and
# misreports AVX (see docs/build.md). It is unpacked into a cache folder, the system's apt state
# is left untouched.
set -euo pipefail

# clang-14 and libfuzzer-14-dev build the fuzz targets (scripts/fuzz.sh, run by .ci/run).
PACKAGES=(g++ cmake ninja-build pkg-config libeigen3-dev libopencv-core-dev libopencv-imgproc-dev
          libopencv-imgcodecs-dev libopencv-videoio-dev libgtest-dev libgmock-dev libbenchmark-dev nlohmann-json3-dev
          libcpp-httplib-dev python3 python3-numpy python3-pil clang-14 libfuzzer-14-dev)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Chromium runs the one browser test (tests/serve/serve_browser_test.cpp), which skips without it;
# a machine that cannot install it still builds and tests everything else.
if ! dpkg-query -W -f='${Status}' chromium 2>/dev/null | grep -q "install ok installed"; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium ||
    echo "setup: chromium could not be installed; the browser test will be skipped"
fi

XSIMD_VERSION_WANTED="13."
CACHE="${TAIHRI_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/taihri}"
XSIMD_ROOT="$CACHE/xsimd13"
if [ ! -f "$XSIMD_ROOT/usr/include/xsimd/xsimd.hpp" ]; then
  echo "setup: fetching xsimd 13 (header-only) from Debian trixie into $XSIMD_ROOT"
  state="$(mktemp -d)"
  trap 'rm -rf "$state"' EXIT
  mkdir -p "$state/lists/partial" "$state/cache/archives/partial" "$state/etc"
  echo "deb http://deb.debian.org/debian trixie main" > "$state/etc/sources.list"
  opts=(-o "Dir::State::Lists=$state/lists" -o "Dir::Cache=$state/cache"
        -o "Dir::Etc::SourceList=$state/etc/sources.list" -o "Dir::Etc::SourceParts=/dev/null"
        -o "APT::Get::List-Cleanup=0")
  apt-get "${opts[@]}" update -qq
  (cd "$state" && apt-get "${opts[@]}" download libxsimd-dev >/dev/null)
  deb="$(ls "$state"/libxsimd-dev_*.deb)"
  case "$(basename "$deb")" in
    libxsimd-dev_${XSIMD_VERSION_WANTED}*) ;;
    *) echo "setup: expected xsimd ${XSIMD_VERSION_WANTED}x, got $(basename "$deb")" >&2; exit 1 ;;
  esac
  rm -rf "$XSIMD_ROOT.tmp" && mkdir -p "$XSIMD_ROOT.tmp"
  dpkg-deb -x "$deb" "$XSIMD_ROOT.tmp"
  rm -rf "$XSIMD_ROOT" && mv "$XSIMD_ROOT.tmp" "$XSIMD_ROOT"
fi
echo "setup: all dependencies present (xsimd at $XSIMD_ROOT)"
