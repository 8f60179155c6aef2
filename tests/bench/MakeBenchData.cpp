// Benchmark input generator (not a test).
// Usage: vdbrecon_make_bench_data las N OUT.las   N random georeferenced points, LAS 1.2
//                                                 point format 3 (the test support's writer)
//        vdbrecon_make_bench_data city N OUT.ply  the demo city block with N points at the
//                                                 local origin, as float x y z nx ny nz: the
//                                                 PLY layout vdb_tool reads
//        vdbrecon_make_bench_data city-xyz N OUT.ply  the same without normals
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "TestData.h"
#include "vdbrecon/engine/DemoScene.h"

namespace {

int writeCity(std::size_t n, const char* path, bool withNormals) {
    vdbrecon::DemoSceneSettings s;
    s.pointCount = n;
    s.origin = {0, 0, 0};
    const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(s);
    std::FILE* f = std::fopen(path, "wb");
    if (!f) {
        std::perror(path);
        return 1;
    }
    std::fprintf(f,
                 "ply\nformat binary_little_endian 1.0\nelement vertex %zu\nproperty float "
                 "x\nproperty float y\n%s",
                 cloud.size(),
                 withNormals ? "property float z\nproperty float nx\nproperty float ny\nproperty "
                               "float nz\nend_header\n"
                             : "property float z\nend_header\n");
    std::vector<float> row(withNormals ? 6 : 3);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        for (int a = 0; a < 3; ++a) {
            row[a] = cloud.positions[i][a];
            if (withNormals) row[3 + a] = cloud.normals[i][a];
        }
        std::fwrite(row.data(), sizeof(float), row.size(), f);
    }
    return std::fclose(f) == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
    const std::string mode = argc == 4 ? argv[1] : "";
    if (mode != "las" && mode != "city" && mode != "city-xyz") {
        std::fprintf(stderr, "usage: %s las|city|city-xyz N OUT\n", argv[0]);
        return 1;
    }
    const std::size_t n = std::strtoull(argv[2], nullptr, 10);
    if (mode != "las") return writeCity(n, argv[3], mode == "city");
    const auto pts = vdbrecon::test::randomPoints(n, 1, {637000, 849000, 450}, 1000.0);
    vdbrecon::test::LasOptions o;
    o.offset = {636000, 848000, 0};
    vdbrecon::test::writeLas(argv[3], pts, o);
    return 0;
}
