#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to a result: installs what is missing, builds
# the vdbrecon executable, and runs it on the embedded default sample.
# Usage: scripts/demo.sh [OUTPUT_FOLDER]   (default: out/demo)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
out=${1:-$root/out/demo}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" vdbrecon
"$build/cli/vdbrecon" demo -o "$out"
echo
echo "demo outputs are in $out"
