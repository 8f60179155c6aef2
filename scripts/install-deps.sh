#!/usr/bin/env bash
# Installs every Debian package that vdbrecon's build, tests, demo and benchmarks need.
# Idempotent: packages already present are left alone, and apt is not touched at all when
# nothing is missing. Runs as root, or through sudo when it is available.
set -euo pipefail

packages=(
    build-essential cmake ninja-build pkg-config
    libopenvdb-dev libopenvdb-tools libtbb-dev libblosc-dev libboost-iostreams-dev
    libopenexr-dev libimath-dev libpng-dev zlib1g-dev
    libgtest-dev libgmock-dev libbenchmark-dev
    libcli11-dev nlohmann-json3-dev libeigen3-dev libnanoflann-dev libqhull-dev
    libmeshoptimizer-dev
    libopenmpi-dev openmpi-bin
    libmimalloc-dev
    clang clang-format libclang-rt-14-dev
    time python3 curl xz-utils
)

missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$p")
    fi
done

if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi

sudo=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        sudo="sudo"
    else
        echo "install-deps: missing packages (${missing[*]}) and not root; install them or rerun as root" >&2
        exit 1
    fi
fi

echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
