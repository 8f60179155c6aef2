#!/usr/bin/env bash
# Builds the libraries, the executable and the tests with AddressSanitizer and
# UndefinedBehaviorSanitizer, and runs the suite. Usage: scripts/sanitize.sh [CTEST_ARGS...]
# The build folder is $VDBRECON_SANITIZE_DIR, default build-sanitize/ at the repository root.
#
# - mimalloc is left out (-DVDBRECON_MIMALLOC=OFF): the sanitizer's allocator must serve every
#   call.
# - Any finding stops its test (halt_on_error, abort_on_error), so a finding is a failed test.
# - Left out of the run, by label: "mpi" (Open MPI's own start-up allocations are reported as
#   leaks) and "install" (it builds a consumer project with the compiler's plain flags).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${VDBRECON_SANITIZE_DIR:-$root/build-sanitize}
"$root/scripts/install-deps.sh"
flags="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
if [ ! -f "$build/CMakeCache.txt" ]; then
    cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DVDBRECON_MIMALLOC=OFF \
        -DCMAKE_CXX_FLAGS="$flags" \
        -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
        -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined"
fi
cmake --build "$build"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir "$build" -j "$(nproc)" --output-on-failure -LE "mpi|install" "$@"
