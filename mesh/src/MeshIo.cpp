// Whole-mesh writers (PLY, OBJ, STL) and TriangleMesh's own checks; the streamed writers are
// in MeshStreams.cpp.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include "MeshRecords.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/LocalFrame.h"
#include "vdbrecon/base/Memory.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon {

bool TriangleMesh::consistent() const {
    if (!normals.empty() && normals.size() != positions.size()) return false;
    if (!segments.empty() && segments.size() != triangles.size()) return false;
    const std::size_t n = positions.size();
    return std::all_of(triangles.begin(), triangles.end(),
                       [n](const auto& t) { return t[0] < n && t[1] < n && t[2] < n; });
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
    const bool keepNormals =
        (wasEmpty || !normals.empty()) && part.normals.size() == part.positions.size();
    if (!keepNormals) normals.clear();
    // The origins are whole numbers (chooseOrigin), so the shift is exact in double.
    const Vec3d shift{part.origin[0] - origin[0], part.origin[1] - origin[1],
                      part.origin[2] - origin[2]};
    for (const Vec3f& p : part.positions) {
        positions.push_back({static_cast<float>(p[0] + shift[0]),
                             static_cast<float>(p[1] + shift[1]),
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

using namespace detail;

void writePly(const TriangleMesh& mesh, std::ostream& stream) {
    const bool useDouble = !isZeroOrigin(mesh.origin);
    const bool hasNormals = !mesh.normals.empty();
    const bool hasSegments = !mesh.segments.empty();
    stream << plyHeader(mesh.vertexCount(), mesh.triangleCount(), useDouble, hasNormals,
                        hasSegments);
    writeRecords(stream, mesh.vertexCount(), plyVertexBytes(useDouble, hasNormals),
                 [&](std::size_t i, unsigned char* p) {
                     ByteCursor out{p};
                     writePlyVertex(out, mesh, i, useDouble);
                 });
    writeRecords(stream, mesh.triangleCount(), kPlyFaceBytes + (hasSegments ? 4 : 0),
                 [&](std::size_t t, unsigned char* p) {
                     ByteCursor out{p};
                     writePlyFace(out, mesh.triangles[t]);
                     if (hasSegments) out.put(mesh.segments[t]);
                 });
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
        appendObjVertex(text, mesh, i, useDouble);
        if (text.size() > (1 << 16)) flush();
    }
    if (hasNormals) {
        for (const Vec3f& n : mesh.normals) {
            appendObjNormal(text, n);
            if (text.size() > (1 << 16)) flush();
        }
    }
    const bool hasSegments = !mesh.segments.empty();
    for (std::size_t t = 0; t < mesh.triangleCount(); ++t) {
        if (hasSegments && (t == 0 || mesh.segments[t] != mesh.segments[t - 1])) {
            text += "g " + segmentGroupName(mesh.segments[t]) + "\n";
        }
        appendObjFace(text, mesh.triangles[t], hasNormals);
        if (text.size() > (1 << 16)) flush();
    }
    flush();
}

void writeStl(const TriangleMesh& mesh, std::ostream& stream) {
    writeStlHeader(stream, mesh.triangleCount());
    auto out = std::make_unique<LittleWriter>(stream);
    for (const auto& tri : mesh.triangles)
        writeStlTriangle(*out, mesh.world(tri[0]), mesh.world(tri[1]), mesh.world(tri[2]));
    out->flush();
}

}  // namespace

void writeMesh(const TriangleMesh& mesh, const std::filesystem::path& path) {
    const MeshFormat format = meshFormatFromPath(path);
    if (!mesh.consistent()) throw InputError(path, "refusing to write an inconsistent mesh");
    AtomicFile file(path);
    switch (format) {
        case MeshFormat::Ply:
            writePly(mesh, file.stream());
            break;
        case MeshFormat::Obj:
            writeObj(mesh, file.stream());
            break;
        case MeshFormat::Stl:
            writeStl(mesh, file.stream());
            break;
    }
    file.commit();
}

}  // namespace vdbrecon
