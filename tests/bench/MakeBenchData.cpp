// Benchmark input generator (not a test): writes N random georeferenced points as LAS 1.2
// point format 3 with the test support's independent writer.
// Usage: vdbrecon_make_bench_data las N OUT.las
#include <cstdio>
#include <cstdlib>
#include <string>

#include "TestData.h"

int main(int argc, char** argv) {
    if (argc != 4 || std::string(argv[1]) != "las") {
        std::fprintf(stderr, "usage: %s las N OUT.las\n", argv[0]);
        return 1;
    }
    const std::size_t n = std::strtoull(argv[2], nullptr, 10);
    const auto pts = vdbrecon::test::randomPoints(n, 1, {637000, 849000, 450}, 1000.0);
    vdbrecon::test::LasOptions o;
    o.offset = {636000, 848000, 0};
    vdbrecon::test::writeLas(argv[3], pts, o);
    return 0;
}
