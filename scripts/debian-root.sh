# Sourced by scripts/test-arm.sh and scripts/package.sh: installs missing host packages and
# builds Debian bookworm roots (mmdebstrap --variant=extract) kept in a cache outside the
# repository, rebuilt only when their package list changes.

TAIHRI_ROOT_SOURCES=("deb http://deb.debian.org/debian bookworm main"
                     "deb http://deb.debian.org/debian bookworm-updates main"
                     "deb http://deb.debian.org/debian-security bookworm-security main")
TAIHRI_CACHE_DIR="${TAIHRI_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/taihri}"

# Installs the Debian packages named that are not installed yet (with sudo unless root).
taihri_install_host_packages() {
  local missing=() p
  for p in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  ((${#missing[@]})) || return 0
  echo "debian-root: installing ${missing[*]}"
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# The multiarch folder name of a Debian architecture.
taihri_multiarch() {
  case "$1" in
    amd64) echo x86_64-linux-gnu ;;
    arm64) echo aarch64-linux-gnu ;;
    *) echo "debian-root: unsupported architecture '$1'" >&2; return 1 ;;
  esac
}

# taihri_debian_root ARCH ROOT PACKAGE...: ROOT holds the packages and their dependencies,
# unpacked (no maintainer scripts run), reused while the stamp of its package list matches.
taihri_debian_root() {
  local arch="$1" root="$2"
  shift 2
  local stamp_key
  stamp_key="$(printf '%s\n' "$arch" "$@" "${TAIHRI_ROOT_SOURCES[@]}" | sha256sum | cut -d' ' -f1)"
  if [ "$(cat "$root/.taihri-root" 2>/dev/null)" = "$stamp_key" ]; then
    echo "debian-root: reusing the $arch root $root (stamp $stamp_key)"
    return 0
  fi
  echo "debian-root: building the $arch root $root (its package list changed or it is missing)"
  local multiarch
  multiarch="$(taihri_multiarch "$arch")"
  rm -rf "$root.tmp"
  mkdir -p "$(dirname "$root")"
  mmdebstrap --quiet --variant=extract --architectures="$arch" --include="$(IFS=,; echo "$*")" \
    bookworm "$root.tmp" "${TAIHRI_ROOT_SOURCES[@]}"
  # extract runs no maintainer scripts, so two things they would do are done here. Absolute
  # symlinks would point into the host's root: make them relative to the root they live in.
  local link target
  find "$root.tmp" -type l -lname '/*' -print0 | while IFS= read -r -d '' link; do
    target="$(readlink "$link")"
    ln -sfn "$(realpath -s -m --relative-to="$(dirname "$link")" "$root.tmp$target")" "$link"
  done
  # update-alternatives would publish the reference BLAS and LAPACK that OpenCV links against.
  local libs="$root.tmp/usr/lib/$multiarch"
  if [ -e "$libs/blas/libblas.so.3" ]; then ln -sfn blas/libblas.so.3 "$libs/libblas.so.3"; fi
  if [ -e "$libs/lapack/liblapack.so.3" ]; then ln -sfn lapack/liblapack.so.3 "$libs/liblapack.so.3"; fi
  echo "$stamp_key" > "$root.tmp/.taihri-root"
  rm -rf "$root" && mv "$root.tmp" "$root"
}

# The arm64 build root: the arm64 builds of the -dev packages scripts/setup.sh installs for the
# host (xsimd is header-only and comes from the host's cache). Sets TAIHRI_ARM_SYSROOT.
TAIHRI_ARM_HOST_PACKAGES=(g++-aarch64-linux-gnu qemu-user mmdebstrap)
TAIHRI_ARM_SYSROOT_PACKAGES=(libc6-dev libstdc++-12-dev libeigen3-dev libopencv-core-dev libopencv-imgproc-dev
                             libopencv-imgcodecs-dev libopencv-videoio-dev libcpp-httplib-dev libgtest-dev
                             libgmock-dev libbenchmark-dev nlohmann-json3-dev)
taihri_arm_sysroot() {
  TAIHRI_ARM_SYSROOT="${TAIHRI_SYSROOT:-$TAIHRI_CACHE_DIR/sysroot-arm64}"
  taihri_install_host_packages "${TAIHRI_ARM_HOST_PACKAGES[@]}"
  taihri_debian_root arm64 "$TAIHRI_ARM_SYSROOT" "${TAIHRI_ARM_SYSROOT_PACKAGES[@]}"
}
