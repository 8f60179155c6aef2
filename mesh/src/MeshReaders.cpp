// Mesh readers: PLY (any encoding), OBJ, STL (binary and ASCII).
#include <algorithm>
#include <array>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>

#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/base/LocalFrame.h"
#include "vdbrecon/base/Memory.h"
#include "vdbrecon/base/PlyFormat.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon {

namespace {

// Appends world positions to a mesh, fixing the origin on the first one.
void addVertex(TriangleMesh& mesh, const Vec3d& w) {
    if (mesh.positions.empty()) mesh.origin = chooseOrigin(w);
    mesh.positions.push_back({static_cast<float>(w[0] - mesh.origin[0]),
                              static_cast<float>(w[1] - mesh.origin[1]),
                              static_cast<float>(w[2] - mesh.origin[2])});
}

// A segment id as stored: NaN and values out of the int32 range are "no segment" (-1), as
// the point readers treat labels.
std::int32_t clampedSegment(double v) {
    if (!(v >= -2147483648.0 && v <= 2147483647.0)) return -1;
    return static_cast<std::int32_t>(v);
}

void addPolygon(TriangleMesh& mesh, const std::vector<std::uint32_t>& corners, std::int32_t segment,
                bool withSegment) {
    for (std::size_t i = 1; i + 1 < corners.size(); ++i) {
        mesh.triangles.push_back({corners[0], corners[i], corners[i + 1]});
        if (withSegment) mesh.segments.push_back(segment);
    }
}

TriangleMesh readPlyMesh(InputFile& file) {
    const std::filesystem::path& path = file.path();
    const PlyHeader header = readPlyHeader(file);
    const auto vertexElement = header.findElement("vertex");
    const auto faceElement = header.findElement("face");
    if (!vertexElement) throw InputError(path, "PLY has no 'vertex' element");
    if (!faceElement)
        throw InputError(path, "PLY has no 'face' element: a point cloud, not a mesh");
    const PlyElement& ve = header.elements[*vertexElement];
    const PlyElement& fe = header.elements[*faceElement];
    const auto x = ve.find("x"), y = ve.find("y"), z = ve.find("z");
    if (!x || !y || !z) throw InputError(path, "PLY vertex element lacks x, y or z");
    const auto nx = ve.find("nx"), ny = ve.find("ny"), nz = ve.find("nz");
    const bool hasNormals = nx && ny && nz;
    auto indices = fe.find("vertex_indices");
    if (!indices) indices = fe.find("vertex_index");
    if (!indices || !fe.properties[*indices].isList) {
        throw InputError(path, "PLY face element lacks a 'vertex_indices' list");
    }
    const auto segment = fe.find("segment");
    if (ve.count > std::numeric_limits<std::uint32_t>::max()) {
        throw InputError(path, "PLY mesh declares " + std::to_string(ve.count) +
                                   " vertices; meshes index at most 2^32 - 1");
    }

    TriangleMesh mesh;
    std::vector<double> values;
    std::vector<std::vector<double>> lists;
    std::vector<std::uint32_t> corners;
    for (std::size_t e = 0; e < header.elements.size(); ++e) {
        const PlyElement& element = header.elements[e];
        PlyRecordReader reader(file, header, e);
        values.assign(element.properties.size(), 0.0);
        lists.assign(element.properties.size(), {});
        if (e == *vertexElement) {
            // Reserve no more than the rest of the file can hold (a record takes at least
            // two bytes per property as text, its fixed size in binary): a header's count
            // must not size the buffer (found by fuzz_ply_mesh: 1.3e9 vertices, 16 GB).
            const std::uint64_t left = file.size() - std::min(file.size(), file.offset());
            const std::uint64_t minRecord =
                header.encoding == PlyEncoding::Ascii
                    ? 2 * element.properties.size()
                    : std::max<std::uint64_t>(element.fixedRecordBytes(), 1);
            mesh.positions.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(
                element.count, left / std::max<std::uint64_t>(minRecord, 1))));
            for (std::uint64_t i = 0; i < element.count; ++i) {
                reader.next(values);
                addVertex(mesh, {values[*x], values[*y], values[*z]});
                if (hasNormals) {
                    mesh.normals.push_back({static_cast<float>(values[*nx]),
                                            static_cast<float>(values[*ny]),
                                            static_cast<float>(values[*nz])});
                }
            }
        } else if (e == *faceElement) {
            for (std::uint64_t i = 0; i < element.count; ++i) {
                reader.next(values, &lists);
                corners.clear();
                for (double v : lists[*indices]) {
                    // Written so that NaN fails too; the index is printed as a number, never
                    // converted out of range (found by fuzz_ply_mesh).
                    if (!(v >= 0 && v < static_cast<double>(ve.count))) {
                        char shown[32];
                        std::snprintf(shown, sizeof shown, "%.17g", v);
                        throw InputError(path, "face " + std::to_string(i) + " uses vertex " +
                                                   shown + " of " + std::to_string(ve.count));
                    }
                    corners.push_back(static_cast<std::uint32_t>(v));
                }
                addPolygon(mesh, corners,
                           segment ? clampedSegment(values[*segment]) : std::int32_t{0},
                           segment.has_value());
            }
        } else {
            reader.skipRemaining();
        }
    }
    return mesh;
}

bool parseDoubles(std::string_view text, double* out, int n) {
    const char* at = text.data();
    const char* end = at + text.size();
    for (int i = 0; i < n; ++i) {
        while (at < end && (*at == ' ' || *at == '\t')) ++at;
        auto [ptr, ec] = std::from_chars(at, end, out[i]);
        if (ec != std::errc()) return false;
        at = ptr;
    }
    return true;
}

TriangleMesh readObjMesh(InputFile& file) {
    const std::filesystem::path& path = file.path();
    TriangleMesh mesh;
    Buffer<Vec3f> fileNormals;
    bool normalsMatchVertices = true;  // every corner's vn index equals its v index
    bool anyNormalRef = false;
    std::int32_t segment = 0;
    bool withSegments = false;
    std::string line;
    std::vector<std::uint32_t> corners;
    auto fail = [&](const std::string& problem) {
        return InputError(path, "line " + std::to_string(file.lineNumber()) + ": " + problem);
    };
    while (file.readLine(line)) {
        std::string_view s(line);
        const auto start = s.find_first_not_of(" \t");
        if (start == std::string_view::npos) continue;
        s.remove_prefix(start);
        if (s.starts_with("v ") || s.starts_with("v\t")) {
            double c[3];
            if (!parseDoubles(s.substr(2), c, 3)) throw fail("bad vertex");
            addVertex(mesh, {c[0], c[1], c[2]});
        } else if (s.starts_with("vn ")) {
            double c[3];
            if (!parseDoubles(s.substr(3), c, 3)) throw fail("bad normal");
            fileNormals.push_back(
                {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])});
        } else if (s.starts_with("g ")) {
            const std::string_view name = s.substr(2);
            withSegments = true;
            if (name == "residual") {
                segment = -1;
            } else if (name.starts_with("segment_")) {
                const auto digits = name.substr(8);
                std::from_chars(digits.data(), digits.data() + digits.size(), segment);
            }
        } else if (s.starts_with("f ")) {
            corners.clear();
            const char* at = s.data() + 2;
            const char* end = s.data() + s.size();
            while (at < end) {
                while (at < end && (*at == ' ' || *at == '\t')) ++at;
                if (at >= end) break;
                long long v = 0, vn = 0;
                auto [ptr, ec] = std::from_chars(at, end, v);
                if (ec != std::errc()) throw fail("bad face corner");
                at = ptr;
                bool haveNormal = false;
                if (at < end && *at == '/') {  // v/vt, v//vn, v/vt/vn
                    ++at;
                    while (at < end && *at != '/' && *at != ' ' && *at != '\t') ++at;
                    if (at < end && *at == '/') {
                        ++at;
                        auto [p2, e2] = std::from_chars(at, end, vn);
                        if (e2 != std::errc()) throw fail("bad face normal index");
                        at = p2;
                        haveNormal = true;
                    }
                }
                const long long count = static_cast<long long>(mesh.positions.size());
                if (v < 0) v += count + 1;  // negative indices count back from the last vertex
                if (v < 1 || v > count)
                    throw fail("face uses vertex " + std::to_string(v) + " of " +
                               std::to_string(count));
                if (haveNormal) {
                    anyNormalRef = true;
                    if (vn < 0) vn += static_cast<long long>(fileNormals.size()) + 1;
                    if (vn != v) normalsMatchVertices = false;
                }
                corners.push_back(static_cast<std::uint32_t>(v - 1));
            }
            if (corners.size() < 3) throw fail("face with fewer than 3 corners");
            addPolygon(mesh, corners, segment, withSegments);
        }
    }
    if (withSegments && mesh.segments.size() != mesh.triangles.size()) {
        // Faces before the first group belong to segment 0.
        mesh.segments.insert(mesh.segments.begin(), mesh.triangles.size() - mesh.segments.size(),
                             0);
    }
    if (anyNormalRef && normalsMatchVertices && fileNormals.size() == mesh.positions.size()) {
        mesh.normals = std::move(fileNormals);
    }
    return mesh;
}

struct BitsHash {
    std::size_t operator()(const std::array<std::uint32_t, 3>& k) const {
        std::uint64_t h = 1469598103934665603ull;
        for (std::uint32_t v : k) h = (h ^ v) * 1099511628211ull;
        return static_cast<std::size_t>(h);
    }
};

TriangleMesh readStlMesh(InputFile& file) {
    const std::filesystem::path& path = file.path();
    TriangleMesh mesh;
    std::unordered_map<std::array<std::uint32_t, 3>, std::uint32_t, BitsHash> weld;
    auto corner = [&](const float p[3]) {
        std::array<std::uint32_t, 3> key;
        std::memcpy(key.data(), p, sizeof(key));
        auto [it, inserted] =
            weld.try_emplace(key, static_cast<std::uint32_t>(mesh.positions.size()));
        if (inserted) addVertex(mesh, {p[0], p[1], p[2]});
        return it->second;
    };
    unsigned char head[84] = {};
    const std::size_t got = file.read(head, sizeof(head));
    const std::uint32_t n = got == 84 ? loadLittle<std::uint32_t>(head + 80) : 0;
    if (got == 84 && file.size() == 84 + 50ull * n) {
        unsigned char rec[50];
        for (std::uint32_t t = 0; t < n; ++t) {
            file.readExact(rec, sizeof(rec), "STL triangle");
            std::array<std::uint32_t, 3> tri;
            for (int c = 0; c < 3; ++c) {
                float p[3];
                for (int a = 0; a < 3; ++a) p[a] = loadLittle<float>(rec + 12 + 12 * c + 4 * a);
                tri[c] = corner(p);
            }
            mesh.triangles.push_back(tri);
        }
        return mesh;
    }
    if (got < 5 || std::memcmp(head, "solid", 5) != 0) {
        throw InputError(path,
                         "not an STL file: binary size does not match its triangle count "
                         "and it does not start with 'solid'");
    }
    file.seek(0);
    std::string line;
    std::vector<std::uint32_t> corners;
    while (file.readLine(line)) {
        std::string_view s(line);
        const auto start = s.find_first_not_of(" \t");
        if (start == std::string_view::npos) continue;
        s.remove_prefix(start);
        if (s.starts_with("vertex")) {
            double c[3];
            if (!parseDoubles(s.substr(6), c, 3)) {
                throw InputError(path,
                                 "line " + std::to_string(file.lineNumber()) + ": bad vertex");
            }
            const float p[3] = {static_cast<float>(c[0]), static_cast<float>(c[1]),
                                static_cast<float>(c[2])};
            corners.push_back(corner(p));
        } else if (s.starts_with("endloop")) {
            if (corners.size() < 3) {
                throw InputError(path, "line " + std::to_string(file.lineNumber()) +
                                           ": facet with fewer than 3 vertices");
            }
            addPolygon(mesh, corners, 0, false);
            corners.clear();
        }
    }
    return mesh;
}

TriangleMesh readMesh(InputFile& file, MeshFormat format) {
    switch (format) {
        case MeshFormat::Ply:
            return readPlyMesh(file);
        case MeshFormat::Obj:
            return readObjMesh(file);
        case MeshFormat::Stl:
            return readStlMesh(file);
    }
    throw InputError(file.path(), "unknown mesh format");
}

}  // namespace

TriangleMesh readMesh(InputFile& input) {
    return readMesh(input, meshFormatFromPath(input.path()));
}

TriangleMesh readMesh(const std::filesystem::path& path) {
    const MeshFormat format = meshFormatFromPath(path);  // before opening: a clearer error
    InputFile file(path);
    return readMesh(file, format);
}

}  // namespace vdbrecon
