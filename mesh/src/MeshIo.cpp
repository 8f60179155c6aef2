// Mesh writers (PLY, OBJ, STL) and TriangleMesh's own checks.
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

// PLY's header: coordinates in double when the mesh has an origin (world coordinates exact).
std::string plyHeader(std::uint64_t vertices, std::uint64_t triangles, bool useDouble,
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
std::size_t plyVertexBytes(bool useDouble, bool hasNormals) {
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
void writePlyVertex(Out& out, const Vec3d& origin, const Vec3f& p, const Vec3f* normal,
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
void writePlyVertex(Out& out, const TriangleMesh& mesh, std::size_t i, bool useDouble) {
    writePlyVertex(out, mesh.origin, mesh.positions[i],
                   mesh.normals.empty() ? nullptr : &mesh.normals[i], useDouble);
}

template <typename Out, typename Index>
void writePlyFace(Out& out, const std::array<Index, 3>& t) {
    out.put(std::uint8_t{3});
    for (Index v : t) out.put(static_cast<std::int32_t>(v));
}

// Writes `count` records of `recordBytes` each, `encode(i, bytes)` storing record i. Blocks
// of records are encoded in parallel (in the caller's task arena) while earlier ones are
// written, in order: the bytes are the same for any number of threads.
template <typename Encode>
void writeRecords(std::ostream& out, std::size_t count, std::size_t recordBytes,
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

void writeStlHeader(std::ostream& out, std::uint64_t triangles) {
    char header[80] = {};
    std::snprintf(header, sizeof(header), "vdbrecon " VDBRECON_VERSION " binary STL");
    out.write(header, sizeof(header));
    if (triangles > 0xffffffffu) throw InputError("mesh too large for STL (2^32 triangles)");
    writeLittle(out, static_cast<std::uint32_t>(triangles));
}

void writeStlTriangle(LittleWriter& out, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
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

void appendObjVertex(std::string& text, const TriangleMesh& mesh, std::size_t i, bool useDouble) {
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

void appendObjNormal(std::string& text, const Vec3f& n) {
    text += "vn";
    for (float c : n) {
        text += ' ';
        appendNumber(text, c);
    }
    text += '\n';
}

// One face; indices are 0-based here, 1-based in the file.
template <typename Index>
void appendObjFace(std::string& text, const std::array<Index, 3>& t, bool hasNormals) {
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

struct MeshStreamWriter::Impl {
    Impl(std::filesystem::path target, const Vec3d& frame, bool withNormals,
         std::optional<std::uint64_t> count)
        : format(meshFormatFromPath(target)),
          origin(frame),
          normals(withNormals),
          useDouble(!isZeroOrigin(frame)),
          expectedVertices(count),
          file(target) {
        if (format == MeshFormat::Ply) {
            // PLY states its counts before the data: vertices follow room for the longest
            // header, and the header, padded to the room with a comment, is written last.
            // Faces go behind the vertices' place when their number is known, else to a
            // side file that commit() appends.
            headerRoom = plyHeader(UINT64_MAX, UINT64_MAX, useDouble, normals, false).size() +
                         kPadLine.size();
            file.stream() << std::string(headerRoom, ' ');
            if (expectedVertices) {
                const std::uint64_t vertexBytes = plyVertexBytes(useDouble, normals);
                faceStream.open(file.tempPath(), std::ios::binary | std::ios::in | std::ios::out);
                faceStream.seekp(
                    static_cast<std::streamoff>(headerRoom + *expectedVertices * vertexBytes));
                faces = std::make_unique<LittleWriter>(faceStream);
            } else {
                faceFile.emplace(target.string() + ".faces");
                faces = std::make_unique<LittleWriter>(faceFile->stream());
            }
        } else if (format == MeshFormat::Stl) {
            writeStlHeader(file.stream(), 0);  // the count is patched by commit()
        } else {
            text += "# vdbrecon " VDBRECON_VERSION "\n";
        }
        if (format != MeshFormat::Obj) main = std::make_unique<LittleWriter>(file.stream());
    }

    static constexpr std::string_view kPadLine = "comment \n";

    void flushText(bool force) {
        if (text.size() > (1 << 16) || (force && !text.empty())) {
            file.stream().write(text.data(), static_cast<std::streamsize>(text.size()));
            text.clear();
        }
    }

    MeshFormat format;
    Vec3d origin;
    bool normals;
    bool useDouble;
    std::optional<std::uint64_t> expectedVertices;
    AtomicFile file;
    std::ofstream faceStream;            ///< PLY with expectedVertices: onto the same file
    std::optional<AtomicFile> faceFile;  ///< PLY otherwise; never committed
    std::unique_ptr<LittleWriter> main, faces;
    std::size_t headerRoom = 0;  ///< PLY: bytes kept for the header
    std::string text;            ///< OBJ output not yet written
    std::uint64_t vertices = 0, triangles = 0;
    bool committed = false;
};

MeshStreamWriter::MeshStreamWriter(const std::filesystem::path& path, const Vec3d& origin,
                                   bool normals, std::optional<std::uint64_t> vertexCount)
    : mImpl(std::make_unique<Impl>(path, origin, normals, vertexCount)) {}

MeshStreamWriter::~MeshStreamWriter() = default;

std::uint64_t MeshStreamWriter::vertexCount() const {
    return mImpl->vertices;
}
std::uint64_t MeshStreamWriter::triangleCount() const {
    return mImpl->triangles;
}

void MeshStreamWriter::append(const TriangleMesh& part, std::span<const std::uint64_t> index) {
    Impl& m = *mImpl;
    const std::filesystem::path& path = m.file.target();
    if (m.committed) throw InputError(path, "mesh stream: append after commit");
    if (index.size() != part.vertexCount() || !part.consistent()) {
        throw InputError(path, "mesh stream: a part's index map must have one entry per vertex");
    }
    if (part.vertexCount() > 0 && part.origin != m.origin) {
        throw InputError(path, "mesh stream: every part must be in the stream's frame");
    }
    if (m.normals && part.normals.size() != part.vertexCount()) {
        throw InputError(path, "mesh stream: the parts must have normals");
    }
    for (std::size_t v = 0; v < index.size(); ++v) {
        if (index[v] > m.vertices)
            throw InputError(path, "mesh stream: vertices must be numbered in order");
        if (index[v] < m.vertices) continue;
        switch (m.format) {
            case MeshFormat::Ply:
                writePlyVertex(*m.main, part, v, m.useDouble);
                break;
            case MeshFormat::Obj:
                appendObjVertex(m.text, part, v, m.useDouble);
                if (m.normals) appendObjNormal(m.text, part.normals[v]);
                m.flushText(false);
                break;
            case MeshFormat::Stl:
                break;
        }
        ++m.vertices;
    }
    if (m.format == MeshFormat::Ply && m.vertices > 0x7fffffffu) {
        throw ResourceError(
            "mesh too large for PLY's int vertex indices (2^31 vertices); write .obj, or one mesh "
            "per tile");
    }
    for (const auto& t : part.triangles) {
        const std::array<std::uint64_t, 3> g = {index[t[0]], index[t[1]], index[t[2]]};
        switch (m.format) {
            case MeshFormat::Ply:
                writePlyFace(*m.faces, g);
                break;
            case MeshFormat::Obj:
                appendObjFace(m.text, g, m.normals);
                m.flushText(false);
                break;
            case MeshFormat::Stl:
                writeStlTriangle(*m.main, part.world(t[0]), part.world(t[1]), part.world(t[2]));
                break;
        }
        ++m.triangles;
    }
}

void MeshStreamWriter::commit() {
    Impl& m = *mImpl;
    std::ostream& out = m.file.stream();
    if (m.main) m.main->flush();
    if (m.expectedVertices && *m.expectedVertices != m.vertices) {
        throw InputError(m.file.target(), "mesh stream: " + std::to_string(m.vertices) +
                                              " vertices written, " +
                                              std::to_string(*m.expectedVertices) + " announced");
    }
    if (m.format == MeshFormat::Ply) {
        m.faces->flush();
        if (m.faceFile) {
            m.faceFile->stream().flush();
            if (!m.faceFile->stream())
                throw IoError(m.file.target(), "write failed (disk full or device error)");
            std::ifstream in(m.faceFile->tempPath(), std::ios::binary);
            out << in.rdbuf();
        } else {
            m.faceStream.close();
            if (m.faceStream.fail())
                throw IoError(m.file.target(), "write failed (disk full or device error)");
        }
        std::string header = plyHeader(m.vertices, m.triangles, m.useDouble, m.normals, false);
        const std::size_t pad = m.headerRoom - header.size();  // >= kPadLine.size()
        header.insert(header.size() - std::string_view("end_header\n").size(),
                      "comment" + std::string(pad - 8, ' ') + "\n");
        out.seekp(0);
        out << header;
    } else if (m.format == MeshFormat::Stl) {
        out.seekp(80);
        if (m.triangles > 0xffffffffu)
            throw InputError(m.file.target(), "mesh too large for STL (2^32 triangles)");
        writeLittle(out, static_cast<std::uint32_t>(m.triangles));
    } else {
        m.flushText(true);
    }
    m.file.commit();
    m.committed = true;
    m.faces.reset();
    m.faceFile.reset();
}

struct PlyMeshFile::Impl {
    explicit Impl(const std::filesystem::path& target) : file(target, AtomicFile::Mode::ByName) {
        if (meshFormatFromPath(target) != MeshFormat::Ply) {
            throw InputError(target, "PlyMeshFile writes .ply files only");
        }
        // Not O_TRUNC: the file is new and empty (AtomicFile.cpp says why it matters).
        fd = ::open(file.tempPath().c_str(), O_WRONLY | O_CLOEXEC);
        if (fd < 0)
            throw IoError(target, std::string("cannot open a temporary file for writing: ") +
                                      std::strerror(errno));
    }
    ~Impl() {
        if (fd >= 0) ::close(fd);
    }

    // pwrite until done: positional, so that parts from several threads need no lock.
    void writeAt(const unsigned char* bytes, std::size_t n, std::uint64_t offset) const {
        while (n > 0) {
            const ssize_t done = ::pwrite(fd, bytes, n, static_cast<off_t>(offset));
            if (done < 0 && errno == EINTR) continue;
            if (done <= 0) {
                throw IoError(file.target(), std::string("write failed: ") +
                                                 std::strerror(done < 0 ? errno : ENOSPC));
            }
            bytes += done;
            n -= static_cast<std::size_t>(done);
            offset += static_cast<std::uint64_t>(done);
        }
    }

    // Reserves the file's blocks: a full disk shows now, before the parts, and ext4 then has
    // no delayed allocation to do when the file is renamed over an existing one (which
    // otherwise writes the whole file back first: 0.4 s for the 10 M city's 496 MB mesh).
    // Filesystems without fallocate() allocate as the parts come.
    void allocate(std::uint64_t bytes) const {
        if (bytes == 0 || ::fallocate(fd, 0, 0, static_cast<off_t>(bytes)) == 0) return;
        if (errno == ENOSPC || errno == EFBIG) {
            throw IoError(file.target(), "no room for the " + std::to_string(bytes) +
                                             "-byte mesh: " + std::strerror(errno));
        }
    }

    AtomicFile file;
    int fd = -1;
    bool begun = false;
    Vec3d origin{0.0, 0.0, 0.0};
    bool useDouble = false;
    std::uint64_t vertices = 0, triangles = 0;
    std::size_t vertexBytes = 0;
    std::uint64_t vertexOffset = 0, faceOffset = 0;
};

PlyMeshFile::PlyMeshFile(const std::filesystem::path& path) : mImpl(std::make_unique<Impl>(path)) {}

PlyMeshFile::~PlyMeshFile() = default;

std::uint64_t PlyMeshFile::vertexCount() const {
    return mImpl->vertices;
}
std::uint64_t PlyMeshFile::triangleCount() const {
    return mImpl->triangles;
}

void PlyMeshFile::begin(const Vec3d& origin, std::uint64_t vertexCount,
                        std::uint64_t triangleCount) {
    Impl& m = *mImpl;
    if (vertexCount > 0x7fffffffu) {
        throw ResourceError(
            "mesh too large for PLY's int vertex indices (2^31 vertices); write .obj, or one mesh "
            "per tile");
    }
    m.origin = origin;
    m.useDouble = !isZeroOrigin(origin);
    m.vertices = vertexCount;
    m.triangles = triangleCount;
    m.vertexBytes = plyVertexBytes(m.useDouble, true);
    const std::string header = plyHeader(vertexCount, triangleCount, m.useDouble, true, false);
    m.writeAt(reinterpret_cast<const unsigned char*>(header.data()), header.size(), 0);
    m.vertexOffset = header.size();
    m.faceOffset = m.vertexOffset + vertexCount * m.vertexBytes;
    m.allocate(m.faceOffset + triangleCount * kPlyFaceBytes);
    m.begun = true;
}

void PlyMeshFile::write(std::uint64_t firstVertex, std::span<const Vec3f> positions,
                        std::span<const Vec3f> normals, std::uint64_t firstTriangle,
                        std::span<const std::array<std::uint32_t, 3>> triangles) {
    const Impl& m = *mImpl;
    if (!m.begun || normals.size() != positions.size() ||
        firstVertex + positions.size() > m.vertices ||
        firstTriangle + triangles.size() > m.triangles) {
        throw InputError(m.file.target(),
                         "PLY mesh file: a part outside the announced mesh, or without normals");
    }
    // Not zero-filled: every byte written is encoded first.
    Buffer<unsigned char> bytes(
        std::max(positions.size() * m.vertexBytes, triangles.size() * kPlyFaceBytes));
    ByteCursor out{bytes.data()};
    for (std::size_t v = 0; v < positions.size(); ++v)
        writePlyVertex(out, m.origin, positions[v], &normals[v], m.useDouble);
    m.writeAt(bytes.data(), positions.size() * m.vertexBytes,
              m.vertexOffset + firstVertex * m.vertexBytes);
    out.at = bytes.data();
    for (const auto& t : triangles) writePlyFace(out, t);
    m.writeAt(bytes.data(), triangles.size() * kPlyFaceBytes,
              m.faceOffset + firstTriangle * kPlyFaceBytes);
}

void PlyMeshFile::commit() {
    Impl& m = *mImpl;
    if (!m.begun || m.fd < 0)
        throw InputError(m.file.target(), "PLY mesh file: commit before begin, or twice");
    const int fd = m.fd;
    m.fd = -1;
    if (::close(fd) != 0)
        throw IoError(m.file.target(), std::string("write failed: ") + std::strerror(errno));
    m.file.commit();
}

}  // namespace vdbrecon
