#include "vdbrecon/engine/Render.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <openvdb/tools/RayIntersector.h>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

struct V3 {
    double x = 0, y = 0, z = 0;
};
V3 operator-(const V3& a, const V3& b) {
    return {a.x - b.x, a.y - b.y, a.z - b.z};
}
V3 operator+(const V3& a, const V3& b) {
    return {a.x + b.x, a.y + b.y, a.z + b.z};
}
V3 operator*(double s, const V3& a) {
    return {s * a.x, s * a.y, s * a.z};
}
double dot(const V3& a, const V3& b) {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
V3 cross(const V3& a, const V3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
V3 unit(const V3& a) {
    const double l = std::sqrt(dot(a, a));
    return l > 0 ? (1.0 / l) * a : a;
}
V3 v3(const Vec3d& a) {
    return {a[0], a[1], a[2]};
}

// The camera's orthonormal frame and its image-plane scale.
struct Frame {
    V3 eye, forward, right, up, light;
    double tanY = 0, tanX = 0;
    int width = 0, height = 0;
    explicit Frame(const Camera& c) : eye(v3(c.eye)), width(c.width), height(c.height) {
        forward = unit(v3(c.target) - eye);
        right = unit(cross(forward, v3(c.up)));
        up = cross(right, forward);
        tanY = std::tan(0.5 * c.fovYDegrees * std::numbers::pi / 180.0);
        tanX = tanY * c.width / c.height;
        // A key light from over the camera's left shoulder.
        light = unit((-1.0) * forward + 0.6 * up + (-0.4) * right);
    }
    V3 ray(double px, double py) const {
        const double sx = (2.0 * (px + 0.5) / width - 1.0) * tanX,
                     sy = (1.0 - 2.0 * (py + 0.5) / height) * tanY;
        return unit(forward + sx * right + sy * up);
    }
};

V3 hueColor(double h) {
    // Hue h in [0, 1) at full saturation, value 0.9.
    const double r = std::clamp(std::abs(h * 6 - 3) - 1, 0.0, 1.0),
                 g = std::clamp(2 - std::abs(h * 6 - 2), 0.0, 1.0),
                 b = std::clamp(2 - std::abs(h * 6 - 4), 0.0, 1.0);
    return {0.15 + 0.75 * r, 0.15 + 0.75 * g, 0.15 + 0.75 * b};
}

// Shaded colour of a surface point: two-sided key light plus ambient over the mode's base.
V3 shade(const Frame& f, V3 n, const V3& world, std::int32_t segment, ColorMode mode,
         const BBoxd& bounds) {
    n = unit(n);
    if (dot(n, world - f.eye) > 0) n = (-1.0) * n;  // seen from behind
    V3 base{0.8, 0.8, 0.8};
    if (mode == ColorMode::Normal) {
        base = {0.5 + 0.5 * n.x, 0.5 + 0.5 * n.y, 0.5 + 0.5 * n.z};
    } else if (mode == ColorMode::Segment) {
        base =
            segment < 0 ? V3{0.6, 0.6, 0.6} : hueColor(std::fmod(0.618033988749895 * segment, 1.0));
    } else {
        const double span = bounds.max[2] - bounds.min[2];
        const double t = span > 0 ? std::clamp((world.z - bounds.min[2]) / span, 0.0, 1.0) : 0.5;
        base = {0.2 + 0.75 * t, 0.35, 0.95 - 0.75 * t};
    }
    const double s = 0.25 + 0.75 * std::max(0.0, dot(n, f.light));
    return s * base;
}

Image blank(const Camera& c) {
    if (c.width <= 0 || c.height <= 0 ||
        static_cast<double>(c.width) * c.height > double(1 << 28)) {
        throw InputError("render: the image size must be positive and at most 2^28 pixels");
    }
    Image img;
    img.width = c.width;
    img.height = c.height;
    img.rgba.assign(static_cast<std::size_t>(c.width) * c.height * 4, 0.0f);
    img.depth.assign(static_cast<std::size_t>(c.width) * c.height,
                     std::numeric_limits<float>::infinity());
    return img;
}

void put(Image& img, std::size_t pixel, const V3& c, double depth) {
    img.rgba[pixel * 4 + 0] = static_cast<float>(c.x);
    img.rgba[pixel * 4 + 1] = static_cast<float>(c.y);
    img.rgba[pixel * 4 + 2] = static_cast<float>(c.z);
    img.rgba[pixel * 4 + 3] = 1.0f;
    img.depth[pixel] = static_cast<float>(depth);
}

}  // namespace

Camera fitCamera(const BBoxd& bounds, View view, int width, int height) {
    Camera c;
    c.width = width;
    c.height = height;
    const Vec3d centre{0.5 * (bounds.min[0] + bounds.max[0]), 0.5 * (bounds.min[1] + bounds.max[1]),
                       0.5 * (bounds.min[2] + bounds.max[2])};
    const double radius =
        0.5 * std::hypot(bounds.max[0] - bounds.min[0], bounds.max[1] - bounds.min[1],
                         bounds.max[2] - bounds.min[2]);
    Vec3d dir{1, -1, 0.8}, up{0, 0, 1};  // from the scene towards the eye
    if (view == View::Top) {
        dir = {0, 0, 1};
        up = {0, 1, 0};
    } else if (view == View::Front) {
        dir = {0, -1, 0};
    } else if (view == View::Side) {
        dir = {1, 0, 0};
    }
    const double len = std::hypot(dir[0], dir[1], dir[2]);
    // The bounding sphere fits the narrower field of view.
    const double tanY = std::tan(0.5 * c.fovYDegrees * std::numbers::pi / 180.0);
    const double tanMin = std::min(tanY, tanY * width / std::max(1, height));
    const double distance = std::max(radius, 1e-9) / std::sin(std::atan(tanMin)) * 1.05;
    c.target = centre;
    c.eye = {centre[0] + dir[0] / len * distance, centre[1] + dir[1] / len * distance,
             centre[2] + dir[2] / len * distance};
    c.up = up;
    return c;
}

Image renderMesh(const TriangleMesh& mesh, const Camera& camera, ColorMode color,
                 const BBoxd& colorBounds) {
    Image img = blank(camera);
    const Frame f(camera);
    const V3 origin = v3(mesh.origin);
    const bool smooth = mesh.normals.size() == mesh.positions.size();
    // Vertices in camera coordinates (x right, y up, z forward) and their pixel positions.
    const std::size_t nv = mesh.vertexCount();
    std::vector<V3> cam(nv);
    for (std::size_t i = 0; i < nv; ++i) {
        const Vec3f& p = mesh.positions[i];
        const V3 d = origin + V3{p[0], p[1], p[2]} - f.eye;
        cam[i] = {dot(d, f.right), dot(d, f.up), dot(d, f.forward)};
    }
    auto toPixel = [&](const V3& c) {
        return std::array<double, 2>{(c.x / c.z / f.tanX + 1.0) * 0.5 * f.width - 0.5,
                                     (1.0 - c.y / c.z / f.tanY) * 0.5 * f.height - 0.5};
    };
    const double nearZ = 1e-6;
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        const auto& tri = mesh.triangles[t];
        const V3 &a = cam[tri[0]], &b = cam[tri[1]], &c = cam[tri[2]];
        if (a.z <= nearZ || b.z <= nearZ || c.z <= nearZ) continue;  // behind the camera
        const auto pa = toPixel(a), pb = toPixel(b), pc = toPixel(c);
        const double area = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
        if (area == 0) continue;
        const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({pa[0], pb[0], pc[0]}))));
        const int x1 =
            std::min(f.width - 1, static_cast<int>(std::floor(std::max({pa[0], pb[0], pc[0]}))));
        const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({pa[1], pb[1], pc[1]}))));
        const int y1 =
            std::min(f.height - 1, static_cast<int>(std::floor(std::max({pa[1], pb[1], pc[1]}))));
        const std::int32_t segment = mesh.segments.empty() ? 0 : mesh.segments[t];
        V3 faceNormal{0, 0, 1};
        if (!smooth) {
            const Vec3f &p0 = mesh.positions[tri[0]], &p1 = mesh.positions[tri[1]],
                        &p2 = mesh.positions[tri[2]];
            faceNormal = cross(V3{p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]},
                               V3{p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]});
        }
        for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
                // Screen-space barycentrics, then perspective-correct ones.
                double w0 = ((pb[0] - x) * (pc[1] - y) - (pb[1] - y) * (pc[0] - x)) / area;
                double w1 = ((pc[0] - x) * (pa[1] - y) - (pc[1] - y) * (pa[0] - x)) / area;
                double w2 = 1.0 - w0 - w1;
                if (w0 < 0 || w1 < 0 || w2 < 0) continue;
                w0 /= a.z;
                w1 /= b.z;
                w2 /= c.z;
                const double sum = w0 + w1 + w2;
                w0 /= sum;
                w1 /= sum;
                w2 /= sum;
                const V3 local = w0 * a + w1 * b + w2 * c;  // camera coordinates
                const double depth = std::sqrt(dot(local, local));
                const std::size_t pixel = static_cast<std::size_t>(y) * f.width + x;
                if (!(depth < img.depth[pixel])) continue;
                const V3 world = f.eye + local.x * f.right + local.y * f.up + local.z * f.forward;
                V3 n = faceNormal;
                if (smooth) {
                    const Vec3f &n0 = mesh.normals[tri[0]], &n1 = mesh.normals[tri[1]],
                                &n2 = mesh.normals[tri[2]];
                    n = w0 * V3{n0[0], n0[1], n0[2]} + w1 * V3{n1[0], n1[1], n1[2]} +
                        w2 * V3{n2[0], n2[1], n2[2]};
                }
                put(img, pixel, shade(f, n, world, segment, color, colorBounds), depth);
            }
        }
    }
    return img;
}

Image renderLevelSets(const std::vector<openvdb::FloatGrid::ConstPtr>& grids, const Camera& camera,
                      ColorMode color, const BBoxd& colorBounds) {
    Image img = blank(camera);
    const Frame f(camera);
    using Intersector = openvdb::tools::LevelSetRayIntersector<openvdb::FloatGrid>;
    std::vector<Intersector> intersectors;
    std::vector<std::int32_t> ids;
    for (std::size_t g = 0; g < grids.size(); ++g) {
        if (grids[g]->getGridClass() != openvdb::GRID_LEVEL_SET || !grids[g]->hasUniformVoxels()) {
            throw InputError("render: grid '" + grids[g]->getName() +
                             "' is not a level set with uniform voxels");
        }
        if (grids[g]->activeVoxelCount() == 0) continue;
        intersectors.emplace_back(*grids[g]);
        const auto meta = grids[g]->getMetadata<openvdb::Int32Metadata>("segment_id");
        ids.push_back(meta ? meta->value() : static_cast<std::int32_t>(g));
    }
    tbb::parallel_for(
        tbb::blocked_range<int>(0, f.height), [&](const tbb::blocked_range<int>& rows) {
            std::vector<Intersector> local(intersectors);  // the intersectors keep per-ray state
            for (int y = rows.begin(); y != rows.end(); ++y) {
                for (int x = 0; x < f.width; ++x) {
                    const V3 d = f.ray(x, y);
                    const openvdb::math::Ray<double> ray(openvdb::Vec3d(f.eye.x, f.eye.y, f.eye.z),
                                                         openvdb::Vec3d(d.x, d.y, d.z));
                    const std::size_t pixel = static_cast<std::size_t>(y) * f.width + x;
                    double best = INFINITY;
                    for (std::size_t g = 0; g < local.size(); ++g) {
                        openvdb::Vec3d hit, normal;
                        if (!local[g].intersectsWS(ray, hit, normal)) continue;
                        const V3 w{hit[0], hit[1], hit[2]};
                        const double depth = std::sqrt(dot(w - f.eye, w - f.eye));
                        if (depth >= best) continue;
                        best = depth;
                        put(img, pixel,
                            shade(f, {normal[0], normal[1], normal[2]}, w, ids[g], color,
                                  colorBounds),
                            depth);
                    }
                }
            }
        });
    return img;
}

}  // namespace vdbrecon
