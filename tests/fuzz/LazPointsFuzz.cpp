// Fuzz target: LAZ and COPC points (LASzip's point-wise and layered compressors), from
// memory. Seeded with LASzip's files (tests/data/pdal): most mutations land in the compressed
// chunks, the chunk table and the VLR that describes them.
#include "FuzzTargets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    vdbrecon::fuzz::readPoints("input.laz", vdbrecon::fuzz::bytesOf(data, size), false);
    return 0;
}
