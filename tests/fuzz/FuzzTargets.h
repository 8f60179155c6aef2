#pragma once
// The body of every fuzz target: bytes in memory through a reader's public entry, as a file
// of the given name would go. The reader's documented errors (vdbrecon::Error) are the
// expected outcome of most inputs; anything else escapes and is a finding: another exception,
// a sanitizer report, a crash, a hang, or a broken contract, which aborts naming it.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/engine/PointReader.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon::fuzz {

[[noreturn]] inline void violated(const char* contract) {
    std::fprintf(stderr, "fuzz target: contract violated: %s\n", contract);
    std::abort();
}

inline std::span<const char> bytesOf(const std::uint8_t* data, std::size_t size) {
    return {reinterpret_cast<const char*>(data), size};
}

/// Reads every point of @p name's bytes. Contract checked: positions are finite (the readers
/// refuse or skip anything else), every attribute array is empty or as long as the batch,
/// and no batch is longer than asked for.
inline void readPoints(const std::string& name, std::span<const char> bytes, bool skipInvalid,
                       const std::optional<BBoxd>& box = std::nullopt) {
    try {
        ReadOptions options;
        options.skipInvalid = skipInvalid;
        options.box = box;
        auto reader = openPointReader(std::make_unique<InputFile>(name, bytes), options);
        PointBatch batch;
        constexpr std::size_t kBatch = 1000;
        while (const std::size_t n = reader->read(batch, kBatch)) {
            if (n > kBatch || n != batch.size()) violated("batch size");
            batch.forEachArray([&](const auto& a) {
                if (!a.empty() && a.size() != n) violated("attribute array size");
            });
            for (const Vec3d& p : batch.positions) {
                if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
                    violated("positions are finite");
                }
            }
        }
    } catch (const Error&) {
    }
}

/// Reads @p name's bytes as a mesh. Contract checked: every triangle's corners are vertices,
/// and normals and segments, when present, match the vertices and triangles.
inline void readMeshBytes(const std::string& name, std::span<const char> bytes) {
    try {
        InputFile input(name, bytes);
        const TriangleMesh mesh = readMesh(input);
        if (!mesh.consistent()) violated("mesh invariants");
    } catch (const Error&) {
    }
}

}  // namespace vdbrecon::fuzz
