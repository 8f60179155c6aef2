// Fuzz target: LAZ and COPC points (LASzip's point-wise and layered compressors), from
// memory. Seeded with LASzip's files (tests/data/pdal): most mutations land in the compressed
// chunks, the chunk table and the VLR that describes them.
#include <optional>

#include "FuzzTargets.h"

// Odd-sized inputs are read with a box, so that COPC hierarchies are walked too.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    std::optional<vdbrecon::BBoxd> box;
    if (size % 2 == 1) box = vdbrecon::BBoxd{{515370, 4918355, 0}, {515380, 4918365, 3000}};
    vdbrecon::fuzz::readPoints("input.laz", vdbrecon::fuzz::bytesOf(data, size), false, box);
    return 0;
}
