#pragma once
// Shared by the benchmarks: a PointCloud seen as OpenVDB's ParticleList, /proc memory, medians.

#include <algorithm>
#include <fstream>
#include <string>
#include <vector>

#include <openvdb/openvdb.h>

#include "vdbrecon/engine/PointCloud.h"

namespace vdbrecon::bench {

/// Every point as a sphere of one radius, in world coordinates.
struct Particles {
    using PosType = openvdb::Vec3R;  // ParticlesToLevelSet's point partitioner asks for it
    const PointCloud& cloud;
    double radius;
    std::size_t size() const { return cloud.size(); }
    void getPos(std::size_t n, openvdb::Vec3R& p) const {
        const auto w = cloud.world(n);
        p = openvdb::Vec3R(w[0], w[1], w[2]);
    }
    void getPosRad(std::size_t n, openvdb::Vec3R& p, openvdb::Real& r) const {
        getPos(n, p);
        r = radius;
    }
};

/// A "VmHWM:" or "VmRSS:" figure of /proc/self/status, in MiB (0 where unknown).
inline double statusMiB(const std::string& field) {
    std::ifstream status("/proc/self/status");
    std::string key;
    while (status >> key) {
        if (key == field) {
            double kb = 0;
            status >> kb;
            return kb / 1024.0;
        }
    }
    return 0.0;
}

/// The median of a non-empty list (the upper one of an even count).
inline double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

}  // namespace vdbrecon::bench
