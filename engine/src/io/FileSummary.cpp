#include "vdbrecon/engine/FileSummary.h"

#include <algorithm>
#include <cctype>
#include <chrono>

#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/base/PlyFormat.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon {

bool isMeshFile(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (ext == ".obj" || ext == ".stl") return true;
    if (ext != ".ply") return false;
    InputFile file(path);
    if (file.size() == 0) return false;  // the point reader names the problem: "empty file"
    const PlyHeader header = readPlyHeader(file);
    const auto face = header.findElement("face");
    return face && header.elements[*face].count > 0;
}

FileSummary summarizeFile(const std::filesystem::path& path, const ReadOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    FileSummary s;
    s.path = path;
    if (isMeshFile(path)) {
        const TriangleMesh mesh = readMesh(path);
        s.kind = FileSummary::Kind::Mesh;
        std::string ext = path.extension().string().substr(1);
        std::transform(ext.begin(), ext.end(), ext.begin(),
                       [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
        s.format = ext;
        s.vertexCount = mesh.vertexCount();
        s.triangleCount = mesh.triangleCount();
        s.meshHasNormals = !mesh.normals.empty();
        s.meshHasSegments = !mesh.segments.empty();
        s.bounds = mesh.bounds();
    } else {
        auto reader = openPointReader(path, options);
        PointBatch batch;
        while (reader->read(batch, 1 << 16) > 0) {
            for (const Vec3d& p : batch.positions) s.bounds.expand(p);
            s.pointCount += batch.size();
        }
        s.skippedInvalid = reader->skippedInvalid();
        s.skippedNoReturn = reader->skippedNoReturn();
        s.points = reader->info();
        s.format = std::string(pointFormatName(s.points->format)) + " " + s.points->encoding;
    }
    s.fileBytes = std::filesystem::file_size(path);
    s.readSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return s;
}

}  // namespace vdbrecon
