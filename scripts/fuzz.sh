#!/usr/bin/env bash
# Fuzzes every reader: builds the libFuzzer targets of tests/fuzz with clang, ASan and UBSan
# in build-fuzz/ ($VDBRECON_FUZZ_DIR), writes the seed corpus, and runs each target for
# SECONDS (default 20) on its growing corpus, the seeds and the committed reproducers, or
# until VDBRECON_FUZZ_RUNS executions when that is set.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (targets: ply_points text_points las_points
# laz_points pcd_points ply_mesh obj_mesh stl_mesh; default all)
#
# A finding (crash, sanitizer report, broken contract, allocation over 2 GiB, an input that
# takes over 10 s) is written to build-fuzz/findings/TARGET/ and makes the script fail. Fix it,
# then commit the input to tests/fuzz/regressions/TARGET/, where the suite replays it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_FUZZ_DIR:-$root/build-fuzz}
seconds=${1:-20}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(ply_points text_points las_points laz_points pcd_points
                                     ply_mesh obj_mesh stl_mesh)
"$root/scripts/install-deps.sh"
if [ ! -f "$build/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$build" -G Ninja -DVDBRECON_FUZZ=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_CXX_COMPILER=clang++ >/dev/null
fi
cmake --build "$build"
bin=$build/tests/fuzz
rm -rf "$build/seeds"
"$bin/vdbrecon_fuzz_seeds" "$build/seeds"

export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
failed=0
printf '%-12s %8s %12s %9s %8s %s\n' target seconds executions "exec/s" corpus findings
for t in "${targets[@]}"; do
    corpus=$build/corpus/$t findings=$build/findings/$t log=$build/logs/$t.log
    mkdir -p "$corpus" "$findings" "$(dirname "$log")"
    inputs=("$corpus" "$build/seeds/$t")
    [ -d "$root/tests/fuzz/regressions/$t" ] && inputs+=("$root/tests/fuzz/regressions/$t")
    rc=0
    runs=()
    [ -n "${VDBRECON_FUZZ_RUNS:-}" ] && runs=(-runs="$VDBRECON_FUZZ_RUNS")
    "$bin/fuzz_$t" "${runs[@]}" -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 \
        -timeout=10 -print_final_stats=1 -artifact_prefix="$findings/" "${inputs[@]}" \
        >"$log" 2>&1 || rc=$?
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
    found=$(find "$findings" -type f | wc -l)
    printf '%-12s %8s %12s %9s %8s %s\n' "$t" "$seconds" "${runs:-?}" "${rate:-?}" \
        "$(find "$corpus" -type f | wc -l)" "$found"
    if [ "$rc" -ne 0 ] || [ "$found" -ne 0 ]; then
        failed=1
        echo "fuzz: $t found a problem (exit $rc); see $log and $findings/" >&2
        grep -E "ERROR|SUMMARY|contract" "$log" | head -5 >&2 || true
    fi
done
exit $failed
