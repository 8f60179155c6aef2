#pragma once
// Reads a whole point file through the streaming interface, in deliberately odd batch sizes.

#include <memory>

#include "vdbrecon/base/InputFile.h"
#include "vdbrecon/engine/PointReader.h"

namespace vdbrecon::test {

struct ReadResult {
    PointBatch points;
    PointFileInfo info;
    std::uint64_t skippedInvalid = 0;
    std::uint64_t skippedNoReturn = 0;
};

inline ReadResult readAll(std::unique_ptr<InputFile> input, const ReadOptions& options = {},
                          std::size_t batchSize = 777) {
    auto reader = openPointReader(std::move(input), options);
    ReadResult r;
    PointBatch b;
    while (reader->read(b, batchSize) > 0) {
        auto add = [](auto& to, const auto& from) {
            to.insert(to.end(), from.begin(), from.end());
        };
        add(r.points.positions, b.positions);
        add(r.points.normals, b.normals);
        add(r.points.colors, b.colors);
        add(r.points.intensities, b.intensities);
        add(r.points.classifications, b.classifications);
        add(r.points.labels, b.labels);
    }
    r.info = reader->info();
    r.skippedInvalid = reader->skippedInvalid();
    r.skippedNoReturn = reader->skippedNoReturn();
    return r;
}

inline ReadResult readAll(const std::filesystem::path& path, const ReadOptions& options = {},
                          std::size_t batchSize = 777) {
    return readAll(std::make_unique<InputFile>(path), options, batchSize);
}

}  // namespace vdbrecon::test
