#pragma once
// Private: the record encoders that mesh files share, whole (writeMesh) or streamed
// (MeshStreamWriter, PlyMeshFile): the same bytes either way.

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include <tbb/parallel_pipeline.h>

#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/Memory.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon::detail {

// Shortest text that reads back to the same value (std::to_chars round-trip guarantee).
template <typename T>
inline void appendNumber(std::string& out, T value) {
    char buf[32];
    auto [ptr, ec] = std::to_chars(buf, buf + sizeof(buf), value);
    out.append(buf, ptr);
}

inline std::string segmentGroupName(std::int32_t segment) {
    if (segment < 0) return "residual";
    char buf[32];
    std::snprintf(buf, sizeof(buf), "segment_%04d", segment);
    return buf;
}

// PLY's header: coordinates in double when the mesh has an origin (world coordinates exact).
inline std::string plyHeader(std::uint64_t vertices, std::uint64_t triangles, bool useDouble,
                             bool hasNormals, bool hasSegments) {
    std::string header = "ply\nformat binary_little_endian 1.0\ncomment vdbrecon " VDBRECON_VERSION
                         "\nelement vertex " +
                         std::to_string(vertices) + "\n";
    const char* coord = useDouble ? "double" : "float";
    for (const char* axis : {"x", "y", "z"})
        header += std::string("property ") + coord + " " + axis + "\n";
    if (hasNormals) header += "property float nx\nproperty float ny\nproperty float nz\n";
    header +=
        "element face " + std::to_string(triangles) + "\nproperty list uchar int vertex_indices\n";
    if (hasSegments) header += "property int segment\n";
    header += "end_header\n";
    return header;
}

// Record sizes of the PLY files written here: x y z as double or float, nx ny nz as float;
// a face is a uchar count (3) and three int indices.
inline std::size_t plyVertexBytes(bool useDouble, bool hasNormals) {
    return (useDouble ? 24 : 12) + (hasNormals ? 12 : 0);
}
constexpr std::size_t kPlyFaceBytes = 13;

// Little-endian values stored one after another from `at`: the record encoders below write
// to this or to a LittleWriter alike.
struct ByteCursor {
    unsigned char* at;
    template <typename T>
    void put(T value) {
        storeEndian(at, value, false);
        at += sizeof(T);
    }
};

// One PLY vertex or face record, to a LittleWriter or a ByteCursor. A vertex is its position,
// origin + p (in double: the same sum as TriangleMesh::world()), then its normal unless
// `normal` is null (a mesh without normals).
template <typename Out>
inline void writePlyVertex(Out& out, const Vec3d& origin, const Vec3f& p, const Vec3f* normal,
                           bool useDouble) {
    if (useDouble) {
        for (int a = 0; a < 3; ++a) out.put(origin[a] + p[a]);
    } else {
        for (float c : p) out.put(c);
    }
    if (normal) {
        for (float c : *normal) out.put(c);
    }
}

template <typename Out>
inline void writePlyVertex(Out& out, const TriangleMesh& mesh, std::size_t i, bool useDouble) {
    writePlyVertex(out, mesh.origin, mesh.positions[i],
                   mesh.normals.empty() ? nullptr : &mesh.normals[i], useDouble);
}

template <typename Out, typename Index>
inline void writePlyFace(Out& out, const std::array<Index, 3>& t) {
    out.put(std::uint8_t{3});
    for (Index v : t) out.put(static_cast<std::int32_t>(v));
}

// Writes `count` records of `recordBytes` each, `encode(i, bytes)` storing record i. Blocks
// of records are encoded in parallel (in the caller's task arena) while earlier ones are
// written, in order: the bytes are the same for any number of threads.
template <typename Encode>
inline void writeRecords(std::ostream& out, std::size_t count, std::size_t recordBytes,
                         const Encode& encode) {
    if (count == 0) return;
    const std::size_t perBlock = std::max<std::size_t>(1, (std::size_t{1} << 18) / recordBytes);
    const std::size_t blocks = (count + perBlock - 1) / perBlock;
    // Blocks leave the pipeline in order, so block k may reuse the buffer of block k - tokens.
    const std::size_t tokens =
        2 * static_cast<std::size_t>(tbb::this_task_arena::max_concurrency());
    std::vector<std::vector<unsigned char>> buffers(tokens);
    std::size_t next = 0;
    tbb::parallel_pipeline(
        tokens, tbb::make_filter<void, std::size_t>(tbb::filter_mode::serial_in_order,
                                                    [&](tbb::flow_control& flow) -> std::size_t {
                                                        if (next == blocks) flow.stop();
                                                        return next++;
                                                    }) &
                    tbb::make_filter<std::size_t, std::size_t>(
                        tbb::filter_mode::parallel,
                        [&](std::size_t k) {
                            const std::size_t first = k * perBlock;
                            const std::size_t last = std::min(count, first + perBlock);
                            std::vector<unsigned char>& bytes = buffers[k % tokens];
                            bytes.resize((last - first) * recordBytes);
                            for (std::size_t i = first; i < last; ++i) {
                                encode(i, bytes.data() + (i - first) * recordBytes);
                            }
                            return k;
                        }) &
                    tbb::make_filter<std::size_t, void>(
                        tbb::filter_mode::serial_in_order, [&](std::size_t k) {
                            const std::vector<unsigned char>& bytes = buffers[k % tokens];
                            out.write(reinterpret_cast<const char*>(bytes.data()),
                                      static_cast<std::streamsize>(bytes.size()));
                        }));
}

inline void writeStlHeader(std::ostream& out, std::uint64_t triangles) {
    char header[80] = {};
    std::snprintf(header, sizeof(header), "vdbrecon " VDBRECON_VERSION " binary STL");
    out.write(header, sizeof(header));
    if (triangles > 0xffffffffu) throw InputError("mesh too large for STL (2^32 triangles)");
    writeLittle(out, static_cast<std::uint32_t>(triangles));
}

inline void writeStlTriangle(LittleWriter& out, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
    const Vec3d u{b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    const Vec3d v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    Vec3d n{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (double& x : n) x = len > 0 ? x / len : 0.0;
    for (double x : n) out.put(static_cast<float>(x));
    for (const Vec3d* p : {&a, &b, &c}) {
        for (double x : *p) out.put(static_cast<float>(x));
    }
    out.put(std::uint16_t{0});
}

inline void appendObjVertex(std::string& text, const TriangleMesh& mesh, std::size_t i,
                            bool useDouble) {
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
}

inline void appendObjNormal(std::string& text, const Vec3f& n) {
    text += "vn";
    for (float c : n) {
        text += ' ';
        appendNumber(text, c);
    }
    text += '\n';
}

// One face; indices are 0-based here, 1-based in the file.
template <typename Index>
inline void appendObjFace(std::string& text, const std::array<Index, 3>& t, bool hasNormals) {
    text += 'f';
    for (Index v : t) {
        text += ' ';
        appendNumber(text, v + 1);
        if (hasNormals) {
            text += "//";
            appendNumber(text, v + 1);
        }
    }
    text += '\n';
}

}  // namespace vdbrecon::detail
