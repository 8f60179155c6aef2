// Mesh files written part by part: MeshStreamWriter (tiles, as they merge) and PlyMeshFile
// (marching cubes' parts, in place).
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

using namespace detail;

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
    // otherwise writes the whole file back first).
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
