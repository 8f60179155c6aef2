// LAZ decoding benchmark helper (not a test), for scripts/check-laz.sh.
// Usage:
//   vdbrecon_laz_bench decode FILE THREADS [RECORDS_OUT]
//       decodes every point of FILE (LAS or LAZ) as the reader does, on THREADS threads, and
//       prints one JSON line: points, record length, seconds, points per second; writes the
//       uncompressed records to RECORDS_OUT when given.
//   vdbrecon_laz_bench repeat FILE COPIES OUT
//       writes a larger LAZ file: FILE's chunks COPIES times over (variable chunks, a new
//       chunk table, the header's counts multiplied), for decoding speed on more points.
#include <tbb/task_arena.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include "LazFiles.h"
#include "TestData.h"
#include "io/FormatReaders.h"
#include "io/LazDecoder.h"

using namespace vdbrecon;

namespace {

int decode(const char* file, int threads, const char* out) {
    std::vector<unsigned char> records;
    const auto t0 = std::chrono::steady_clock::now();
    tbb::task_arena(threads).execute([&] { records = detail::readLasRecords(file); });
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::string b = test::readBytes(file);
    const std::size_t len = test::loadAt<std::uint16_t>(b, 105);
    const std::size_t n = records.size() / len;
    std::printf(
        "{\"points\": %zu, \"recordLength\": %zu, \"threads\": %d, \"seconds\": %.6f, "
        "\"pointsPerSecond\": %.0f}\n",
        n, len, threads, s, static_cast<double>(n) / s);
    if (out) {
        std::ofstream f(out, std::ios::binary);
        f.write(reinterpret_cast<const char*>(records.data()),
                static_cast<std::streamsize>(records.size()));
    }
    return 0;
}

int repeat(const char* file, int copies, const char* out) {
    std::string b = test::readBytes(file);
    const std::uint32_t pointOffset = test::loadAt<std::uint32_t>(b, 96);
    const auto table = test::loadAt<std::uint64_t>(b, pointOffset);
    const std::size_t vlr = test::laszipVlrPayload(b);
    if (vlr == 0) throw std::runtime_error(std::string(file) + ": not LAZ");
    std::vector<detail::laz::Chunk> chunks;
    if (!detail::laz::decodeChunkTable(
            reinterpret_cast<const unsigned char*>(b.data()) + table + 8, b.size() - table - 8,
            test::loadAt<std::uint32_t>(b, table + 4), test::loadAt<std::uint32_t>(b, vlr + 12),
            pointOffset + 8, chunks)) {
        throw std::runtime_error(std::string(file) + ": corrupt chunk table");
    }
    const bool extended = b[25] >= 4;
    std::uint64_t points =
        extended ? test::loadAt<std::uint64_t>(b, 247) : test::loadAt<std::uint32_t>(b, 107);
    if (test::loadAt<std::uint32_t>(b, vlr + 12) != detail::laz::kVariableChunks) {
        chunks.back().points = static_cast<std::uint32_t>(
            points - (chunks.size() - 1) * std::uint64_t(test::loadAt<std::uint32_t>(b, vlr + 12)));
    }
    std::string head = b.substr(0, pointOffset + 8);
    test::storeAt<std::uint32_t>(head, vlr + 12, detail::laz::kVariableChunks);
    points *= static_cast<std::uint64_t>(copies);
    if (points > 0xFFFFFFFFu && !extended) throw std::runtime_error("too many points for LAS 1.2");
    test::storeAt<std::uint32_t>(head, 107, extended ? 0u : static_cast<std::uint32_t>(points));
    for (int r = 0; r < 5; ++r)
        test::storeAt<std::uint32_t>(head, 111 + 4 * r, 0);  // returns: unknown
    if (extended) {
        test::storeAt<std::uint64_t>(head, 235, 0);  // no EVLRs (COPC's hierarchy would be wrong)
        test::storeAt<std::uint32_t>(head, 243, 0);
        test::storeAt<std::uint64_t>(head, 247, points);
        for (int r = 0; r < 15; ++r) test::storeAt<std::uint64_t>(head, 255 + 8 * r, 0);
    }
    std::string data;
    std::vector<std::uint32_t> counts, sizes;
    for (int c = 0; c < copies; ++c) {
        for (const auto& k : chunks) {
            data += b.substr(k.offset, k.bytes);
            counts.push_back(k.points);
            sizes.push_back(static_cast<std::uint32_t>(k.bytes));
        }
    }
    test::storeAt<std::uint64_t>(head, pointOffset, head.size() + data.size());
    test::writeBytes(out, head + data + test::encodeLazChunkTable(counts, sizes, true));
    std::printf("wrote %s: %llu points in %zu chunks\n", out,
                static_cast<unsigned long long>(points), counts.size());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc >= 4 && std::strcmp(argv[1], "decode") == 0) {
            return decode(argv[2], std::max(1, std::atoi(argv[3])), argc > 4 ? argv[4] : nullptr);
        }
        if (argc == 5 && std::strcmp(argv[1], "repeat") == 0) {
            return repeat(argv[2], std::max(1, std::atoi(argv[3])), argv[4]);
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbrecon_laz_bench: %s\n", e.what());
        return 1;
    }
    std::fprintf(stderr, "usage: %s decode FILE THREADS [RECORDS_OUT] | repeat FILE COPIES OUT\n",
                 argv[0]);
    return 2;
}
