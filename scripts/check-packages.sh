#!/usr/bin/env bash
# Checks the Debian packages scripts/package.sh made for one architecture:
#   - dpkg-deb --info: name, version (the project's), architecture, the dev package's Depends;
#   - dpkg-deb --contents: exactly the expected files (nothing of tests, benchmarks, fixtures);
#   - no path of the build machine (the checkout, the build folders, the arm64 root) inside;
#   - a root made of the taihri package's Depends alone (mmdebstrap, cached), with taihri and
#     taihri-demo unpacked into it (dpkg -x): every library of the CLI and of libtaihri resolves
#     inside it, `taihri --version` reports the version, and the demo request is answered
#     (arm64: under qemu-aarch64);
#   - amd64: the consumer project (tests/consumer) builds with find_package(taihri) against the
#     three packages unpacked into a scratch prefix, its C (taihri::taihri) and C++
#     (taihri::session) programs, the same C program built with one `cc $(pkg-config ...)` line
#     and the installed Python module answer the demo frame exactly as the CLI does.
# Usage: scripts/check-packages.sh amd64|arm64 PACKAGE-DIR   (scratch files in PACKAGE-DIR/../package-check)
set -euo pipefail
cd "$(dirname "$0")/.."
ARCH="$1"
PACKAGES="$(realpath "$2")"
source scripts/debian-root.sh
# Debian's python3, whose dist-packages layout the package follows, with numpy and PIL
# (scripts/setup.sh), as for the Python module's tests (tests/CMakeLists.txt).
PYTHON="${TAIHRI_PYTHON3:-/usr/bin/python3}"
MA="$(taihri_multiarch "$ARCH")"
WORK="$(dirname "$PACKAGES")/package-check"
rm -rf "$WORK" && mkdir -p "$WORK"

fail() { echo "check-packages ($ARCH): $*" >&2; exit 1; }
only() {  # the one file matching a pattern
  local matches=($1)
  [ ${#matches[@]} = 1 ] && [ -f "${matches[0]}" ] || fail "expected one $1, found: ${matches[*]}"
  echo "${matches[0]}"
}
RUNTIME_DEB="$(only "$PACKAGES/taihri_*_$ARCH.deb")"
DEV_DEB="$(only "$PACKAGES/libtaihri-dev_*_$ARCH.deb")"
DEMO_DEB="$(only "$PACKAGES/taihri-demo_*_all.deb")"
DEB_VERSION="$(dpkg-deb -f "$RUNTIME_DEB" Version)"
VERSION="${DEB_VERSION%-*}"
PROJECT_VERSION="$(sed -n 's/^project(taihri VERSION \([0-9.]*\) .*/\1/p' CMakeLists.txt)"
[ "$VERSION" = "$PROJECT_VERSION" ] || fail "package version $VERSION, project() says $PROJECT_VERSION"

echo "== check-packages ($ARCH): control fields"
field_is() {  # DEB FIELD VALUE
  local got
  got="$(dpkg-deb -f "$1" "$2")"
  [ "$got" = "$3" ] || fail "$(basename "$1"): $2 is '$got', expected '$3'"
}
for deb in "$RUNTIME_DEB" "$DEV_DEB" "$DEMO_DEB"; do
  dpkg-deb --info "$deb"
  field_is "$deb" Version "$DEB_VERSION"
done
field_is "$RUNTIME_DEB" Package taihri
field_is "$RUNTIME_DEB" Architecture "$ARCH"
field_is "$DEV_DEB" Package libtaihri-dev
field_is "$DEV_DEB" Architecture "$ARCH"
field_is "$DEV_DEB" Depends "taihri (= $DEB_VERSION), libopencv-core-dev"
field_is "$DEMO_DEB" Package taihri-demo
field_is "$DEMO_DEB" Architecture all
RUNTIME_DEPENDS="$(dpkg-deb -f "$RUNTIME_DEB" Depends)"
# "libfoo (>= 1), libbar | libbaz": the first package of each alternative, without versions.
read -r -a depend_names <<<"$(sed -e 's/([^)]*)//g' -e 's/|[^,]*//g' -e 's/,/ /g' <<<"$RUNTIME_DEPENDS")"
for lib in libc6 libstdc++6 libgcc-s1 libopencv-core406 libopencv-imgcodecs406 libcpp-httplib0.11; do
  [[ " ${depend_names[*]} " == *" $lib "* ]] || fail "taihri's Depends lack $lib: $RUNTIME_DEPENDS"
done
# (Listings are read whole before grep -q: an early exit would fail the pipe under pipefail.)
control_files="$(dpkg-deb --ctrl-tarfile "$RUNTIME_DEB" | tar -t)"
grep -qx './shlibs' <<<"$control_files" || fail "taihri has no shlibs file"

echo "== check-packages ($ARCH): contents"
files_of() { dpkg-deb --contents "$1" | awk '$1 !~ /^d/ {print $6}' | sed 's|^\./||' | sort; }
expect_files() {  # DEB, then the expected paths on stdin
  local expected
  expected="$(sort)"
  if ! diff <(echo "$expected") <(files_of "$1") >"$WORK/contents.diff"; then
    cat "$WORK/contents.diff" >&2
    fail "$(basename "$1") holds other files than expected (< expected, > in the package)"
  fi
  echo "$(basename "$1"): $(wc -l <<<"$expected") files as expected"
}
{
  echo usr/bin/taihri
  echo "usr/lib/$MA/libtaihri.so.${VERSION%%.*}"
  echo "usr/lib/$MA/libtaihri.so.$VERSION"
  (cd python && find taihri -type f -not -path '*__pycache__*' | sed 's|^|usr/lib/python3/dist-packages/|')
  for doc in README.md docs/json-schema.md docs/deploy-arm.md docs/python.md docs/serving.md; do
    echo "usr/share/doc/taihri/$(basename "$doc")"
  done
} | expect_files "$RUNTIME_DEB"
{
  (cd include && ls taihri/*.h | sed 's|^|usr/include/|')
  echo usr/include/taihri/version.h
  echo "usr/lib/$MA/libtaihri.so"
  for layer in session eval decode qwen3vl image model tokenizer kernels; do echo "usr/lib/$MA/libtaihri_$layer.a"; done
  for f in taihriConfig.cmake taihriConfigVersion.cmake taihriTargets.cmake taihriTargets-release.cmake; do
    echo "usr/lib/$MA/cmake/taihri/$f"
  done
  echo "usr/lib/$MA/pkgconfig/taihri.pc"
} | expect_files "$DEV_DEB"
{
  echo usr/share/taihri/demo/taihri-demo-q8.taihri
  (cd apps/demo && ls images/* | sed 's|^|usr/share/taihri/demo/|')
} | expect_files "$DEMO_DEB"

echo "== check-packages ($ARCH): no path of the build machine inside"
SDK="$WORK/sdk"
for deb in "$RUNTIME_DEB" "$DEV_DEB" "$DEMO_DEB"; do dpkg -x "$deb" "$SDK"; done
machine_paths=("$(pwd)" "$(dirname "$PACKAGES")" "$TAIHRI_CACHE_DIR")
for path in "${machine_paths[@]}"; do
  if found="$(grep -rlF "$path" "$SDK")"; then fail "files naming $path: $found"; fi
done
# The CMake and pkg-config files find the prefix from their own location. CMake's generated
# files name the install prefix in one place only: to tell a load through a symlink such as
# /lib -> /usr/lib from a relocated copy.
if found="$(grep -nE '"/[^"]|=/|-[IL]/' "$SDK/usr/lib/$MA/cmake/taihri/"* "$SDK/usr/lib/$MA/pkgconfig/taihri.pc" |
            grep -vE '_realOrig|set\((_IMPORT_PREFIX|PACKAGE_PREFIX_DIR) "/usr[^"]*"\)$|:[0-9]+:#')"; then
  fail "absolute paths: $found"
fi

echo "== check-packages ($ARCH): a root of the Depends alone, with taihri and taihri-demo"
DEPS_ROOT="$TAIHRI_CACHE_DIR/depends-root-$ARCH"
taihri_debian_root "$ARCH" "$DEPS_ROOT" "${depend_names[@]}"
ROOT="$WORK/root"
cp -al "$DEPS_ROOT" "$ROOT"
dpkg -x "$RUNTIME_DEB" "$ROOT"
dpkg -x "$DEMO_DEB" "$ROOT"
# The loader's default folders, inside the root (a few libraries, e.g. armadillo, live in /usr/lib).
library_path="$ROOT/usr/lib/$MA:$ROOT/lib/$MA:$ROOT/usr/lib:$ROOT/lib"
in_root() {
  if [ "$ARCH" = arm64 ]; then
    qemu-aarch64 -L "$ROOT" "$ROOT/lib/ld-linux-aarch64.so.1" --library-path "$library_path" "$@"
  else
    "$ROOT/lib64/ld-linux-x86-64.so.2" --library-path "$library_path" "$@"
  fi
}
# The loader falls back to the host's folders for what the root lacks, so check where each
# library came from.
for binary in usr/bin/taihri "usr/lib/$MA/libtaihri.so.$VERSION"; do
  listing="$(in_root --list "$ROOT/$binary")"
  if grep -q "not found" <<<"$listing"; then fail "$binary: libraries missing from the Depends: $(grep "not found" <<<"$listing")"; fi
  while read -r lib; do
    [[ "$lib" == "$ROOT"/* ]] || fail "$binary loads $lib from outside the root of its Depends"
  done < <(sed -n 's/.*=> \(\/[^ ]*\) (0x.*/\1/p' <<<"$listing")
done
echo "every library of taihri and libtaihri resolves inside the root"
reported="$(in_root "$ROOT/usr/bin/taihri" --version)"
[ "$reported" = "taihri $VERSION" ] || fail "taihri --version says '$reported', expected 'taihri $VERSION'"
DEMO="$ROOT/usr/share/taihri/demo"
read -r FX FY CX CY PROMPT < <("$PYTHON" -c 'import json, sys; m = json.load(open(sys.argv[1]))
print(m["fx"], m["fy"], m["cx"], m["cy"], m["prompt"])' "$DEMO/images/frame0.json")
in_root "$ROOT/usr/bin/taihri" run --model "$DEMO/taihri-demo-q8.taihri" --image "$DEMO/images/frame0.png" \
  --fx "$FX" --fy "$FY" --cx "$CX" --cy "$CY" --prompt "$PROMPT" --threads 1 --json "$WORK/cli.json" >/dev/null
answers=("$WORK/cli.json")

if [ "$ARCH" = amd64 ]; then
  echo "== check-packages ($ARCH): the consumer project against the unpacked packages"
  "$PYTHON" -c 'import sys; from PIL import Image; Image.open(sys.argv[1]).convert("RGB").save(sys.argv[2])' \
    "$DEMO/images/frame0.png" "$WORK/frame0.ppm"
  cmake -S tests/consumer -B "$WORK/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=$SDK/usr" >/dev/null
  found_at="$(sed -n 's/^taihri_DIR:PATH=//p' "$WORK/consumer/CMakeCache.txt")"
  [ "$found_at" = "$SDK/usr/lib/$MA/cmake/taihri" ] || fail "the consumer found taihri at $found_at"
  ninja -C "$WORK/consumer" >/dev/null
  # The one-line build a C user types, through pkg-config.
  PKG_CONFIG_PATH="$SDK/usr/lib/$MA/pkgconfig" sh -c \
    'cc -Wall -Werror -o "$1/consumer_c_pkgconfig" tests/consumer/consumer_c.c tests/consumer/ppm.c $(pkg-config --cflags --libs taihri)' \
    sh "$WORK"
  export LD_LIBRARY_PATH="$SDK/usr/lib/$MA"
  for program in consumer/consumer_c consumer/consumer_session consumer_c_pkgconfig; do
    libraries="$(ldd "$WORK/$program")"
    if grep -q 'libtaihri.so' <<<"$libraries" && ! grep -qF "$SDK/usr/lib/$MA/libtaihri.so.${VERSION%%.*} " <<<"$libraries"; then
      fail "$program loads another libtaihri: $(grep libtaihri <<<"$libraries")"
    fi
    out="$WORK/$(basename "$program").txt"
    "$WORK/$program" "$DEMO/taihri-demo-q8.taihri" "$WORK/frame0.ppm" "$FX" "$FY" "$CX" "$CY" "$PROMPT" >"$out"
    answers+=("$out")
  done
  PYTHONPATH="$SDK/usr/lib/python3/dist-packages" TAIHRI_LIBRARY="$SDK/usr/lib/$MA/libtaihri.so.${VERSION%%.*}" \
    "$PYTHON" - "$DEMO/taihri-demo-q8.taihri" "$DEMO/images/frame0.png" "$FX" "$FY" "$CX" "$CY" "$PROMPT" \
    >"$WORK/python.json" <<'PY'
import json, os, sys
import numpy as np
from PIL import Image
import taihri
model, image, fx, fy, cx, cy, prompt = sys.argv[1:]
if not taihri.__file__.startswith(os.environ["PYTHONPATH"]):
    sys.exit(f"python: taihri imported from {taihri.__file__}, not the package")
rgb = np.asarray(Image.open(image).convert("RGB"))
with taihri.Session(model, threads=1) as session:
    print(json.dumps(session.run(rgb, fx=float(fx), fy=float(fy), cx=float(cx), cy=float(cy), prompt=prompt)))
PY
  unset LD_LIBRARY_PATH
  answers+=("$WORK/python.json")
fi
"$PYTHON" tests/consumer/check_answers.py "$VERSION" "${answers[@]}"
echo "check-packages ($ARCH): all checks passed"
