// Fuzz target: XYZ / PTS / CSV / TXT points, from memory.
#include "FuzzTargets.h"

// The reader's rules differ by extension (a PTS count line): the input's size picks one, and
// odd sizes are read with skipInvalid, so that every combination is reached without a
// framing byte that would make the corpus files differ from real files.
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const char* const kNames[] = {"input.xyz", "input.pts", "input.csv", "input.txt"};
    vdbrecon::fuzz::readPoints(kNames[(size / 2) % 4], vdbrecon::fuzz::bytesOf(data, size),
                               size % 2 == 1);
    return 0;
}
