#!/usr/bin/env bash
# Checks vdbrecon's LAZ decoder against an independent one, laz-perf (npm's WebAssembly build
# of Hobu's LASzip-compatible decoder), and compares their speed. Not a test: it installs
# laz-perf with npm (network, once) and reads ../shared/data.
# Usage: scripts/check-laz.sh [REPEATS] [FILE.laz ...]
#   Default files: the LAZ and COPC files of ../shared/data/raw/pdal, the cut ones of
#   tests/data/pdal, and two larger ones made by repeating chunks (autzen_trim x 40, 4.4 M
#   points; lone-star x 8, 4.2 M points). For each file: every record vdbrecon decodes must
#   equal laz-perf's, byte for byte; then REPEATS (default 3) alternated timed runs of
#   laz-perf and of vdbrecon on 1 and 2 threads, whose medians are printed with the ratios.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_BUILD_DIR:-$root/build}
work=${VDBRECON_BENCH_DIR:-/tmp/vdbrecon-bench}/laz
repeats=${1:-3}
shift || true
files=("$@")
"$root/scripts/install-deps.sh"
if ! command -v npm > /dev/null; then
    apt-get install -y --no-install-recommends nodejs npm > /dev/null
fi
"$root/scripts/build.sh" vdbrecon_laz_bench
mkdir -p "$work"
[ -f "$work/npm/node_modules/laz-perf/package.json" ] ||
    npm install --prefix "$work/npm" --no-audit --no-fund laz-perf@0.0.7 > /dev/null
modules=$work/npm/node_modules
bench=$build/tests/vdbrecon_laz_bench
shared=$root/../shared/data/raw/pdal
if [ ${#files[@]} -eq 0 ]; then
    [ -f "$work/autzen_x40.laz" ] || "$bench" repeat "$shared/autzen_trim.laz" 40 "$work/autzen_x40.laz"
    [ -f "$work/lone-star_x8.laz" ] || "$bench" repeat "$shared/lone-star.copc.laz" 8 "$work/lone-star_x8.laz"
    files=("$shared/autzen_trim.laz" "$shared/lone-star.copc.laz" "$root"/tests/data/pdal/*.laz
           "$work/autzen_x40.laz" "$work/lone-star_x8.laz")
fi
field() { sed -n "s/.*\"$1\": *\([0-9.e+-]*\).*/\1/p"; }
median() { sort -g | awk '{v[NR] = $1} END {print v[int((NR + 1) / 2)]}'; }
failed=0
printf '%-26s %9s %-9s %14s %14s %14s %8s %8s\n' file points records "laz-perf pt/s" \
    "vdbrecon 1t" "vdbrecon 2t" "1t/lp" "2t/1t"
for f in "${files[@]}"; do
    node "$root/scripts/laz-perf-decode.mjs" "$modules" "$f" "$work/laz-perf.bin" > /dev/null
    "$bench" decode "$f" 1 "$work/vdbrecon.bin" > /dev/null
    if cmp -s "$work/laz-perf.bin" "$work/vdbrecon.bin"; then same=identical; else same=DIFFER; failed=1; fi
    lp=() one=() two=()
    for _ in $(seq "$repeats"); do
        lp+=("$(node "$root/scripts/laz-perf-decode.mjs" "$modules" "$f" | field pointsPerSecond)")
        one+=("$("$bench" decode "$f" 1 | field pointsPerSecond)")
        two+=("$("$bench" decode "$f" 2 | field pointsPerSecond)")
    done
    points=$("$bench" decode "$f" 1 | field points)
    mlp=$(printf '%s\n' "${lp[@]}" | median)
    m1=$(printf '%s\n' "${one[@]}" | median)
    m2=$(printf '%s\n' "${two[@]}" | median)
    printf '%-26s %9s %-9s %14.0f %14.0f %14.0f %7.2fx %7.2fx\n' "$(basename "$f")" "$points" "$same" \
        "$mlp" "$m1" "$m2" "$(echo "$m1 / $mlp" | bc -l)" "$(echo "$m2 / $m1" | bc -l)"
done
rm -f "$work/laz-perf.bin" "$work/vdbrecon.bin"
exit $failed
