#!/usr/bin/env bash
# The bad-input matrix: every malformed case of the reader tests and a set of hostile inputs
# and options, through each command, as a Markdown table of exit code, the message's first
# line and the files left beside the output. Usage: scripts/bad-input.sh [BUILD_DIR]
# (default build/; needs the vdbrecon executable and tests/vdbrecon_fuzz_seeds built there).
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
exe=$build/cli/vdbrecon
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$build/tests/vdbrecon_fuzz_seeds" "$work/seeds" >/dev/null
mkdir -p "$work/in"
for f in "$work"/seeds/*/malformed_*; do cp "$f" "$work/in/${f##*/malformed_}"; done
# Hostile inputs beyond the readers' cases.
printf 'ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float intensity\nend_header\n0 0 0 nan\n1 0 0 1e300\n0 1 0 -5\n' >"$work/in/NanIntensity.ply"
printf '1e300 0 0\n-1e300 1 1\n0 0 1\n' >"$work/in/HugeCoordinates.xyz"
for i in $(seq 0 199); do echo "$((i))e-2 0 0"; done >"$work/in/Collinear.xyz"
mkdir -p "$work/in/Folder.xyz"
head -c 100 /dev/urandom >"$work/in/Random.vdb"
printf 'BD' >"$work/in/Short.vdb"
printf '' >"$work/in/Empty.ply"

good=$work/good.xyz
"$exe" demo --city 20000 --no-preview -o "$work/good.ply" >/dev/null
row() {  # name, command words... (OUT is the output folder)
    local name=$1
    shift
    rm -rf "$work/out"
    mkdir -p "$work/out"
    local msg code
    msg=$(cd "$work/out" && "$exe" "$@" 2>&1 >/dev/null | grep -v '^\(bucket\|read\|tiles\|splat\|mesh\):' | head -1)
    code=$(cd "$work/out" && "$exe" "$@" >/dev/null 2>&1; echo $?)
    local left
    left=$(ls -A "$work/out" | tr '\n' ' ')
    msg=${msg//$work\//}
    printf '| %s | `%s` | %s | %s | %s |\n' "$name" "$1" "$code" "${msg:0:110}" "${left:--}"
}
echo "| input | command | exit | message | files left |"
echo "|---|---|---|---|---|"
for f in "$work"/in/*; do
    n=${f##*/}
    case "$n" in
    *.vdb)
        row "$n" info "$f"
        row "$n" mesh "$f" -o o.ply
        ;;
    *)
        row "$n" info "$f"
        row "$n" convert "$f" -o o.ply
        row "$n" reconstruct "$f" -o o.ply --no-preview
        row "$n" segment "$f" -o o.ply
        row "$n" splat "$f" -o o.vdb
        ;;
    esac
done
g=$work/good.ply
row "--voxel 0" reconstruct "$g" -o o.ply --voxel 0
row "--voxel nan" reconstruct "$g" -o o.ply --voxel nan
row "--voxel inf" reconstruct "$g" -o o.ply --voxel inf
row "--voxel 1e-9" reconstruct "$g" -o o.ply --voxel 1e-9
row "--threads 100000" reconstruct "$g" -o o.ply --threads 100000
row "output = input" convert "$g" -o "$g"
row "output = input" reconstruct "$g" -o "$g"
row "missing file" reconstruct "$work/none.ply" -o o.ply
row "read-only folder" reconstruct "$g" -o /proc/o.ply
