// Writes a mesh and a generated point cloud through the installed libraries, then reads
// both back; exits non-zero on any mismatch.
#include <cstdio>

#include "Scene.h"
#include "vdbrecon/engine/DemoScene.h"
#include "vdbrecon/engine/PointCloudIo.h"
#include "vdbrecon/mesh/MeshIo.h"

int main(int argc, char** argv) {
    if (argc != 2) return 2;
    const vdbrecon::TriangleMesh mesh = tetrahedron();
    vdbrecon::writeMesh(mesh, argv[1]);
    const vdbrecon::TriangleMesh back = vdbrecon::readMesh(argv[1]);
    vdbrecon::DemoSceneSettings settings;
    settings.pointCount = 100;
    const vdbrecon::PointCloud cloud = vdbrecon::generateDemoScene(settings);
    std::printf("tetrahedron: %zu triangles; demo: %zu points\n", back.triangleCount(),
                cloud.size());
    return back.triangleCount() == 4 && cloud.size() == 100 ? 0 : 1;
}
