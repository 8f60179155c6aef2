#include "vdbrecon/volume/LevelSetOps.h"

#include <openvdb/tools/LevelSetFilter.h>
#include <openvdb/tools/ParticlesToLevelSet.h>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/volume/SplatSettings.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon {

namespace {

// OpenVDB's ParticleList interface over float offsets from an origin (index space is local).
struct Spheres {
    using PosType = openvdb::Vec3R;  // asked for by ParticlesToLevelSet's point partitioner
    std::span<const Vec3f> positions;
    Vec3d origin;
    double radius;
    std::size_t size() const { return positions.size(); }
    void getPos(std::size_t n, openvdb::Vec3R& p) const {
        const Vec3f& q = positions[n];
        p = openvdb::Vec3R(origin[0] + q[0], origin[1] + q[1], origin[2] + q[2]);
    }
    void getPosRad(std::size_t n, openvdb::Vec3R& p, openvdb::Real& r) const {
        getPos(n, p);
        r = radius;
    }
};

}  // namespace

void smoothLevelSet(openvdb::FloatGrid& grid, int steps) {
    if (steps < 0) throw InputError("smoothing steps must be >= 0");
    if (steps == 0) return;
    if (grid.getGridClass() != openvdb::GRID_LEVEL_SET)
        throw InputError("smoothing needs a level set");
    openvdb::tools::LevelSetFilter<openvdb::FloatGrid> filter(grid);
    for (int i = 0; i < steps; ++i) filter.meanCurvature();
}

openvdb::FloatGrid::Ptr splatSpheres(std::span<const Vec3f> positions, const Vec3d& origin,
                                     double voxelSize, double radiusVoxels, double bandVoxels) {
    initializeOpenVdb();
    if (!(voxelSize > 0) || !(bandVoxels >= 1))
        throw InputError("splat: voxel size must be > 0 and band >= 1 voxel");
    if (!(radiusVoxels >= 1.5)) {
        throw InputError(
            "sphere splat: the radius must be at least 1.5 voxels (smaller spheres are dropped)");
    }
    auto grid = openvdb::FloatGrid::create(static_cast<float>(bandVoxels * voxelSize));
    openvdb::math::Transform::Ptr xform =
        openvdb::math::Transform::createLinearTransform(voxelSize);
    const Vec3d anchor = latticeAnchor(origin, voxelSize);
    xform->postTranslate(openvdb::Vec3d(anchor[0], anchor[1], anchor[2]));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName("surface");
    if (positions.empty()) return grid;
    // A hair over the requested radius: ParticlesToLevelSet drops spheres under 1.5 voxels
    // and the world-to-index division can round 1.5 down.
    openvdb::tools::particlesToSdf(
        Spheres{positions, origin, radiusVoxels * voxelSize * (1 + 1e-9)}, *grid);
    return grid;
}

}  // namespace vdbrecon
