// Fuzz target: PCD points (ascii, binary and binary_compressed), from memory.
#include "FuzzTargets.h"

// Odd-sized inputs are read with skipInvalid, so both ways of meeting a non-finite point run.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    vdbrecon::fuzz::readPoints("input.pcd", vdbrecon::fuzz::bytesOf(data, size), size % 2 == 1);
    return 0;
}
