#!/usr/bin/env bash
# Benchmarks (not tests). Usage: scripts/bench.sh read [POINTS] | mc [REPEATS] | splat [POINTS...]
#   splat: points per second of vdbrecon's oriented splat and OpenVDB's particlesToSdf on the
#         same generated city points (default 1 M and 10 M), same voxel size and band.
#   mc:   marching cubes, vdbrecon's extractor against OpenVDB's volumeToMesh in the same
#         process on the same grids (sphere r=400 voxels; a ~50 M voxel city scene), at 1 and
#         2 threads; medians of REPEATS runs (default 3).
#   read: reading speed of a generated binary PLY (double xyz, normals, labels) and a LAS 1.2
#         file of POINTS points (default 10,000,000), through `vdbrecon info`, which streams
#         every point and computes the bounds. Three runs each; the median is reported.
# Output files go to $VDBRECON_BENCH_DIR (default /tmp/vdbrecon-bench); they are large.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
work=${VDBRECON_BENCH_DIR:-/tmp/vdbrecon-bench}
what=${1:-read}
"$root/scripts/install-deps.sh"
"$root/scripts/build.sh" vdbrecon vdbrecon_make_bench_data vdbrecon_mc_bench vdbrecon_splat_bench
mkdir -p "$work"
exe="$build/cli/vdbrecon"

median_read() {  # prints "seconds MB/s Mpoints/s" of the median of three `info` runs
    local file=$1
    for _ in 1 2 3; do
        "$exe" info "$file" | awk '/^read in:/ {gsub(/[(),]/, ""); print $3, $5, $7}'
    done | sort -n | sed -n 2p
}

case "$what" in
    read)
        points=${2:-10000000}
        ply="$work/demo/demo_points.ply"
        las="$work/points.las"
        [ -f "$ply" ] && [ "$("$exe" info --json "$ply" | awk -F': ' '/"points"/ {print $2+0}')" = "$points" ] ||
            "$exe" demo --points "$points" -o "$work/demo" > /dev/null
        [ -f "$las" ] || "$build/tests/vdbrecon_make_bench_data" las "$points" "$las"
        printf '%-32s %12s %10s %10s %12s\n' file bytes seconds MB/s Mpoints/s
        for f in "$ply" "$las"; do
            read -r s mbs mps < <(median_read "$f")
            printf '%-32s %12s %10s %10s %12s\n' "$(basename "$f")" "$(stat -c %s "$f")" "$s" "$mbs" "$mps"
        done
        ;;
    mc)
        "$build/tests/vdbrecon_mc_bench" "$work" "${2:-3}"
        ;;
    splat)
        shift
        "$build/tests/vdbrecon_splat_bench" "$@"
        ;;
    *)
        echo "usage: scripts/bench.sh read [POINTS] | mc [REPEATS] | splat [POINTS...]" >&2
        exit 1
        ;;
esac
