// Fuzz target: OBJ meshes, from memory.
#include "FuzzTargets.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    vdbrecon::fuzz::readMeshBytes("input.obj", vdbrecon::fuzz::bytesOf(data, size));
    return 0;
}
