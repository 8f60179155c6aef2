#!/usr/bin/env bash
# Builds the libraries, the executable and the tests with sanitizers and runs the suite.
# Usage: scripts/sanitize.sh [--thread] [CTEST_ARGS...]
#
# Default: AddressSanitizer and UndefinedBehaviorSanitizer, in build-sanitize/
# ($VDBRECON_SANITIZE_DIR); CI runs this. The whole suite runs except, by label, "mpi" (Open
# MPI's own start-up allocations are reported as leaks) and "install" (it builds a consumer
# project with the compiler's plain flags).
#
# --thread: ThreadSanitizer, in build-tsan/ ($VDBRECON_TSAN_DIR), on the tests of the parallel
# passes (splat, marching cubes, normals, orientation, segmentation, tiles, the pipeline).
# The tests run on oneTBB and OpenVDB built with ThreadSanitizer (scripts/tsan-deps.sh builds
# the installed versions' sources into build-tsan/deps-tsan/, once): Debian's libtbb.so and
# libopenvdb.so are not instrumented, so the sanitizer could not see how TBB hands tasks
# between threads nor what OpenVDB's precompiled tools do in them, and would report their
# hand-offs as races (docs/robustness.md). scripts/tsan.supp names the one race in OpenVDB's
# own code that the tests meet, by its top frame.
#
# Both builds: -O1 -g1 (line tables are all a report needs, and full debug information would
# double the build), NDEBUG as in the release build, mimalloc and the benchmarks left out
# (the sanitizer's allocator must serve every call). Any finding fails its test.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
mode=address
if [ "${1:-}" = "--thread" ]; then
    mode=thread
    shift
fi
"$root/scripts/install-deps.sh"
if [ "$mode" = address ]; then
    build=${VDBRECON_SANITIZE_DIR:-$root/build-sanitize}
    sanitizers=address,undefined
    extra="-fno-sanitize-recover=undefined"
else
    build=${VDBRECON_TSAN_DIR:-$root/build-tsan}
    sanitizers=thread
    extra=""
fi
if [ ! -f "$build/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=None \
        -DVDBRECON_MIMALLOC=OFF -DVDBRECON_BUILD_BENCHMARKS=OFF \
        -DCMAKE_CXX_FLAGS="-O1 -g1 -DNDEBUG -fsanitize=$sanitizers -fno-omit-frame-pointer $extra" \
        -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=$sanitizers" \
        -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=$sanitizers"
fi
if [ "$mode" = address ]; then
    cmake --build "$build"
    export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
    export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    ctest --test-dir "$build" -j "$(nproc)" --output-on-failure -LE "mpi|install" "$@"
else
    cmake --build "$build" --target vdbrecon_volume_tests vdbrecon_mesh_tests \
        vdbrecon_engine_tests
    deps="$build/deps-tsan/lib"
    "$root/scripts/tsan-deps.sh" "$build/deps-tsan"
    export LD_LIBRARY_PATH="$deps${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    # The tests must load the instrumented libraries, not Debian's.
    for exe in "$build"/tests/vdbrecon_{volume,mesh,engine}_tests; do
        for lib in libtbb.so.12 libopenvdb.so.10.0; do
            if ! ldd "$exe" | grep -q "$lib => $deps/"; then
                echo "sanitize: $exe does not load $deps/$lib" >&2
                exit 1
            fi
        done
    done
    export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$root/scripts/tsan.supp"
    ctest --test-dir "$build" -j "$(nproc)" --output-on-failure \
        -R "Splat|MarchingCubes|Normals|Orient|Segment|Tiles|Reconstruct|Thread" \
        -E "NOT_BUILT|^Cli" "$@"
fi
