#!/usr/bin/env bash
# Configures (once) and builds vdbrecon in Release. Usage: scripts/build.sh [TARGET...]
# The build folder is $VDBRECON_BUILD_DIR, default build/ at the repository root.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
if [ ! -f "$build/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
if [ $# -eq 0 ]; then
    cmake --build "$build"
else
    for target in "$@"; do cmake --build "$build" --target "$target"; done
fi
