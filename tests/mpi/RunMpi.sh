#!/usr/bin/env bash
# ctest label "mpi": tiles over 3 MPI ranks (two workers, oversubscribed on one machine).
# 1. The mesh and .vdb are the single-process files, and the report shows that every worker
#    made tiles (rank 0 plans, hands out and merges).
# 2. A worker killed mid-run (SIGKILL, as the kernel's OOM killer does) fails the run with the
#    launcher's message naming the rank, leaves no output and no temporary file beside it,
#    and --resume then finishes it with the same bytes.
# Usage: RunMpi.sh VDBRECON MPIEXEC WORK_DIR
set -euo pipefail
exe=$1 mpiexec=$2 work=$3
rm -rf "$work"
mkdir -p "$work"
cd "$work"
# Open MPI refuses root unless told; CI containers run as root.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
fail() {
    echo "FAIL: $*" >&2
    exit 1
}
# The .vdb format stores a fresh UUID (36 characters at byte 21): compare around it.
same_vdb() {
    cmp -s <(head -c 21 "$1") <(head -c 21 "$2") && cmp -s <(tail -c +58 "$1") <(tail -c +58 "$2")
}
mpi() { "$mpiexec" -np 3 --oversubscribe "$exe" "$@"; }

"$exe" demo --city 80000 --no-preview -o city.ply >/dev/null
common=(reconstruct city.ply --tile-size 12 --voxel 0.2 --threads 1)
"$exe" "${common[@]}" -o one.ply --vdb one.vdb >/dev/null

mpi "${common[@]}" -o three.ply --vdb three.vdb --report three.json >/dev/null
cmp -s one.ply three.ply || fail "3 ranks wrote another mesh than 1 process"
same_vdb one.vdb three.vdb || fail "3 ranks wrote another .vdb than 1 process"
per_rank=$(tr -d ' \n' <three.json | grep -o '"tiles_per_rank":\[[0-9,]*\]' | grep -o '\[.*\]')
[ -n "$per_rank" ] || fail "the report has no tiles_per_rank"
IFS=, read -r r0 r1 r2 rest <<<"${per_rank//[\[\]]/}"
[ "$r0" = 0 ] && [ "${r1:-0}" -gt 0 ] && [ "${r2:-0}" -gt 0 ] && [ -z "${rest:-}" ] ||
    fail "tiles per rank $per_rank: every worker should have made tiles, rank 0 none"

# Kill rank 2 once the first tiles are done.
mpi "${common[@]}" -o killed.ply --work-dir killed.tiles >killed.out 2>killed.err &
launcher=$!
victim=""
for _ in $(seq 1 600); do
    if [ -z "$victim" ] && compgen -G "killed.tiles/mesh_*.bin" >/dev/null; then
        for pid in $(pgrep -f -- "-o killed.ply" || true); do
            if tr '\0' '\n' <"/proc/$pid/environ" 2>/dev/null | grep -qx "OMPI_COMM_WORLD_RANK=2"; then
                victim=$pid
            fi
        done
        [ -n "$victim" ] && kill -KILL "$victim"
    fi
    kill -0 "$launcher" 2>/dev/null || break
    sleep 0.05
done
code=0
wait "$launcher" || code=$?
[ -n "$victim" ] || fail "the run ended before a worker could be killed (exit $code)"
[ "$code" -ne 0 ] || fail "the run with a killed worker exited 0"
grep -qiE "rank 2|signal 9|killed" killed.err killed.out ||
    fail "no message names the killed rank: $(cat killed.err)"
[ ! -e killed.ply ] || fail "a killed run left its output"
leftovers=$(find . -maxdepth 1 -name '.killed.ply*' | head -1)
[ -z "$leftovers" ] || fail "a killed run left $leftovers"
mpi "${common[@]}" -o killed.ply --work-dir killed.tiles --resume >/dev/null
cmp -s one.ply killed.ply || fail "the resumed run wrote another mesh than 1 process"
echo "mpi: 3 ranks match 1 process, tiles per rank $per_rank; killed rank 2 (exit $code), resumed"
