#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to a tested build: installs what is missing,
# builds everything (Release), runs the whole ctest suite. Extra arguments go to ctest,
# e.g. scripts/test.sh -L slow, or -LE slow to leave the slow tests out.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh"
cd "$build"
ctest --output-on-failure -j "$(nproc)" "$@"
