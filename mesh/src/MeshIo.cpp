// Mesh writers (PLY, OBJ, STL) and TriangleMesh's own checks.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>

#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/volume/AtomicFile.h"
#include "vdbrecon/volume/BinaryIo.h"
#include "vdbrecon/volume/Error.h"
#include "vdbrecon/volume/LocalFrame.h"

namespace vdbrecon {

bool TriangleMesh::consistent() const {
    if (!normals.empty() && normals.size() != positions.size()) return false;
    if (!segments.empty() && segments.size() != triangles.size()) return false;
    const std::size_t n = positions.size();
    return std::all_of(triangles.begin(), triangles.end(), [n](const auto& t) {
        return t[0] < n && t[1] < n && t[2] < n;
    });
}

BBoxd TriangleMesh::bounds() const {
    BBoxd box;
    for (std::size_t i = 0; i < positions.size(); ++i) box.expand(world(i));
    return box;
}

void TriangleMesh::append(const TriangleMesh& part, std::int32_t segment) {
    const bool wasEmpty = positions.empty() && triangles.empty();
    if (wasEmpty) origin = part.origin;
    const auto base = static_cast<std::uint32_t>(positions.size());
    const bool keepNormals = (wasEmpty || !normals.empty()) && part.normals.size() == part.positions.size();
    if (!keepNormals) normals.clear();
    // The origins are whole numbers (chooseOrigin), so the shift is exact in double.
    const Vec3d shift{part.origin[0] - origin[0], part.origin[1] - origin[1], part.origin[2] - origin[2]};
    for (const Vec3f& p : part.positions) {
        positions.push_back({static_cast<float>(p[0] + shift[0]), static_cast<float>(p[1] + shift[1]),
                             static_cast<float>(p[2] + shift[2])});
    }
    if (keepNormals) normals.insert(normals.end(), part.normals.begin(), part.normals.end());
    if (segments.size() != triangles.size()) segments.assign(triangles.size(), 0);
    for (const auto& t : part.triangles) {
        triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
        segments.push_back(segment);
    }
}

MeshFormat meshFormatFromPath(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (ext == ".ply") return MeshFormat::Ply;
    if (ext == ".obj") return MeshFormat::Obj;
    if (ext == ".stl") return MeshFormat::Stl;
    throw InputError(path, "unknown mesh format '" + ext + "' (expected .ply, .obj or .stl)");
}

namespace {

// Shortest text that reads back to the same value (std::to_chars round-trip guarantee).
template <typename T>
void appendNumber(std::string& out, T value) {
    char buf[32];
    auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value);
    out.append(buf, ptr);
}

std::string segmentGroupName(std::int32_t segment) {
    if (segment < 0) return "residual";
    char buf[32];
    std::snprintf(buf, sizeof(buf), "segment_%04d", segment);
    return buf;
}

void writePly(const TriangleMesh& mesh, std::ostream& out) {
    const bool useDouble = !isZeroOrigin(mesh.origin);
    const bool hasNormals = !mesh.normals.empty();
    const bool hasSegments = !mesh.segments.empty();
    std::string header = "ply\nformat binary_little_endian 1.0\ncomment vdbrecon " VDBRECON_VERSION
                         "\nelement vertex " + std::to_string(mesh.vertexCount()) + "\n";
    const char* coord = useDouble ? "double" : "float";
    for (const char* axis : {"x", "y", "z"}) header += std::string("property ") + coord + " " + axis + "\n";
    if (hasNormals) header += "property float nx\nproperty float ny\nproperty float nz\n";
    header += "element face " + std::to_string(mesh.triangleCount()) +
              "\nproperty list uchar int vertex_indices\n";
    if (hasSegments) header += "property int segment\n";
    header += "end_header\n";
    out << header;
    for (std::size_t i = 0; i < mesh.vertexCount(); ++i) {
        if (useDouble) {
            const Vec3d w = mesh.world(i);
            for (double c : w) writeLittle(out, c);
        } else {
            for (float c : mesh.positions[i]) writeLittle(out, c);
        }
        if (hasNormals) {
            for (float c : mesh.normals[i]) writeLittle(out, c);
        }
    }
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        writeLittle<std::uint8_t>(out, 3);
        for (std::uint32_t v : mesh.triangles[t]) writeLittle(out, static_cast<std::int32_t>(v));
        if (hasSegments) writeLittle(out, mesh.segments[t]);
    }
}

void writeObj(const TriangleMesh& mesh, std::ostream& out) {
    const bool useDouble = !isZeroOrigin(mesh.origin);
    const bool hasNormals = !mesh.normals.empty();
    std::string text;
    text.reserve(1 << 16);
    auto flush = [&] {
        out.write(text.data(), static_cast<std::streamsize>(text.size()));
        text.clear();
    };
    text += "# vdbrecon " VDBRECON_VERSION "\n";
    for (std::size_t i = 0; i < mesh.vertexCount(); ++i) {
        text += "v";
        for (int a = 0; a < 3; ++a) {
            text += ' ';
            if (useDouble) {
                appendNumber(text, mesh.world(i)[a]);
            } else {
                appendNumber(text, mesh.positions[i][a]);
            }
        }
        text += '\n';
        if (text.size() > (1 << 16)) flush();
    }
    if (hasNormals) {
        for (const Vec3f& n : mesh.normals) {
            text += "vn";
            for (float c : n) {
                text += ' ';
                appendNumber(text, c);
            }
            text += '\n';
            if (text.size() > (1 << 16)) flush();
        }
    }
    const bool hasSegments = !mesh.segments.empty();
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        if (hasSegments && (t == 0 || mesh.segments[t] != mesh.segments[t - 1])) {
            text += "g " + segmentGroupName(mesh.segments[t]) + "\n";
        }
        text += 'f';
        for (std::uint32_t v : mesh.triangles[t]) {
            text += ' ';
            appendNumber(text, v + 1);
            if (hasNormals) {
                text += "//";
                appendNumber(text, v + 1);
            }
        }
        text += '\n';
        if (text.size() > (1 << 16)) flush();
    }
    flush();
}

void writeStl(const TriangleMesh& mesh, std::ostream& out) {
    char header[80] = {};
    std::snprintf(header, sizeof(header), "vdbrecon " VDBRECON_VERSION " binary STL");
    out.write(header, sizeof(header));
    if (mesh.triangleCount() > 0xffffffffu) throw InputError("mesh too large for STL (2^32 triangles)");
    writeLittle(out, static_cast<std::uint32_t>(mesh.triangleCount()));
    for (const auto& tri : mesh.triangles) {
        const Vec3d a = mesh.world(tri[0]), b = mesh.world(tri[1]), c = mesh.world(tri[2]);
        const Vec3d u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
        const Vec3d v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        Vec3d n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (double& x : n) x = len > 0 ? x / len : 0.0;
        for (double x : n) writeLittle(out, static_cast<float>(x));
        for (const Vec3d* p : {&a, &b, &c}) {
            for (double x : *p) writeLittle(out, static_cast<float>(x));
        }
        writeLittle<std::uint16_t>(out, 0);
    }
}

}  // namespace

void writeMesh(const TriangleMesh& mesh, const std::filesystem::path& path) {
    const MeshFormat format = meshFormatFromPath(path);
    if (!mesh.consistent()) throw InputError(path, "refusing to write an inconsistent mesh");
    AtomicFile file(path);
    switch (format) {
        case MeshFormat::Ply: writePly(mesh, file.stream()); break;
        case MeshFormat::Obj: writeObj(mesh, file.stream()); break;
        case MeshFormat::Stl: writeStl(mesh, file.stream()); break;
    }
    file.commit();
}

}  // namespace vdbrecon
