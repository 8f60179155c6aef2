#pragma once
// Test support for LAZ files: where things are in one, and an encoder for LASzip's chunk
// table, so that tests can give a LAZ file any table they like (chunks that claim too few
// bytes, too many points). The encoder is the arithmetic
// encoder the format's tables are written with (A. Said's, with 32-bit intervals) and the
// integer corrector coding, written from the format's description, separately from the
// decoder under test; a round trip through the decoder checks both.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

namespace vdbrecon::test {

/// A little-endian @p T at byte @p at of @p bytes (which must hold it).
template <typename T>
T loadAt(const std::string& bytes, std::size_t at) {
    T v;
    std::memcpy(&v, bytes.data() + at, sizeof v);
    return v;
}
/// Overwrites the @p T at byte @p at of @p bytes.
template <typename T>
void storeAt(std::string& bytes, std::size_t at, T v) {
    std::memcpy(bytes.data() + at, &v, sizeof v);
}

/// @brief Offset of the "laszip encoded" VLR's payload in a LAZ file's bytes; 0 if none.
inline std::size_t laszipVlrPayload(const std::string& b) {
    std::size_t at = loadAt<std::uint16_t>(b, 94);
    for (std::uint32_t i = 0; i < loadAt<std::uint32_t>(b, 100); ++i) {
        if (b.compare(at + 2, 14, "laszip encoded") == 0) return at + 54;
        at += 54 + loadAt<std::uint16_t>(b, at + 20);
    }
    return 0;
}

/// The root cube of PDAL's lone-star.copc.laz: centre x, y, z and half its side.
constexpr double kLoneStarRoot[4] = {515388.9821250001, 4918360.743875001, 2343.2761250001004,
                                     20.379875000100583};

/// @brief A layered LAZ file (point format 6 without extra items) as a COPC file: a "copc"
/// info VLR first, with the octree's root cube @p root, and at the end a hierarchy whose root
/// page points to one page listing the file's chunks, in order, under @p keys (level, x, y, z
/// each). @p edit may change that page's entries (32 bytes each) before it is written.
inline std::string layeredLazAsCopc(const std::string& laz, const double root[4],
                                    const std::vector<std::array<std::int32_t, 4>>& keys,
                                    const std::function<void(std::string&)>& edit = {}) {
    const std::size_t header = loadAt<std::uint16_t>(laz, 94);
    const auto pointOffset = loadAt<std::uint32_t>(laz, 96);
    std::string vlr(54 + 160, '\0');
    vlr.replace(2, 4, "copc");
    storeAt<std::uint16_t>(vlr, 18, 1);
    storeAt<std::uint16_t>(vlr, 20, 160);
    for (int i = 0; i < 4; ++i) storeAt<double>(vlr, 54 + 8 * i, root[i]);
    const std::uint32_t shift = static_cast<std::uint32_t>(vlr.size());
    std::string b = laz.substr(0, header) + vlr + laz.substr(header);
    storeAt<std::uint32_t>(b, 96, pointOffset + shift);
    storeAt<std::uint32_t>(b, 100, loadAt<std::uint32_t>(laz, 100) + 1);
    storeAt<std::uint64_t>(b, pointOffset + shift, loadAt<std::uint64_t>(laz, pointOffset) + shift);
    auto entry = [](const std::array<std::int32_t, 4>& key, std::uint64_t offset,
                    std::int32_t bytes, std::int32_t points) {
        std::string e(32, '\0');
        for (int i = 0; i < 4; ++i) storeAt<std::int32_t>(e, 4 * i, key[i]);
        storeAt<std::uint64_t>(e, 16, offset);
        storeAt<std::int32_t>(e, 24, bytes);
        storeAt<std::int32_t>(e, 28, points);
        return e;
    };
    // The chunks, one after the other: the first record (30 bytes), the count, nine layer
    // sizes and the layers.
    std::string page;
    std::uint64_t at = pointOffset + 8;
    for (const auto& key : keys) {
        std::uint64_t bytes = 30 + 4 + 36;
        for (int l = 0; l < 9; ++l) bytes += loadAt<std::uint32_t>(laz, at + 34 + 4 * l);
        page += entry(key, at + shift, static_cast<std::int32_t>(bytes),
                      loadAt<std::int32_t>(laz, at + 30));
        at += bytes;
    }
    if (edit) edit(page);
    const std::uint64_t pageAt = b.size();
    b += page;
    const std::uint64_t rootAt = b.size();
    b += entry({0, 0, 0, 0}, pageAt, static_cast<std::int32_t>(page.size()), -1);
    storeAt<std::uint64_t>(b, header + 54 + 40, rootAt);
    storeAt<std::uint64_t>(b, header + 54 + 48, 32);
    return b;
}

/// @brief The bytes of a chunk table: version 0, the count, then each chunk's point count
/// (when @p variable) and byte count, coded against the previous chunk's.
inline std::string encodeLazChunkTable(const std::vector<std::uint32_t>& points,
                                       const std::vector<std::uint32_t>& bytes, bool variable) {
    struct Symbols {
        explicit Symbols(std::uint32_t symbols) : count(symbols, 1), dist(symbols, 0), n(symbols) {
            cycle = n;
            update();
            cycle = until = (n + 6) >> 1;
        }
        void update() {
            if ((total += cycle) > (1u << 15)) {
                total = 0;
                for (auto& c : count) total += (c = (c + 1) >> 1);
            }
            const std::uint32_t scale = 0x80000000u / total;
            std::uint32_t sum = 0;
            for (std::uint32_t k = 0; k < n; ++k) {
                dist[k] = (scale * sum) >> 16;
                sum += count[k];
            }
            cycle = std::min((5 * cycle) >> 2, (n + 6) << 3);
            until = cycle;
        }
        std::vector<std::uint32_t> count, dist;
        std::uint32_t n, total = 0, cycle = 0, until = 0;
    };
    struct Bit {
        void update() {
            if ((total += cycle) > (1u << 13)) {
                total = (total + 1) >> 1;
                zeros = (zeros + 1) >> 1;
                if (zeros == total) ++total;
            }
            p0 = (zeros * (0x80000000u / total)) >> 18;
            cycle = std::min((5 * cycle) >> 2, 64u);
            until = cycle;
        }
        std::uint32_t zeros = 1, total = 2, p0 = 1u << 12, cycle = 4, until = 4;
    };
    struct Encoder {
        std::string out;
        std::uint32_t base = 0, length = 0xFFFFFFFFu;
        void carry() {
            std::size_t i = out.size() - 1;
            while (static_cast<unsigned char>(out[i]) == 0xFF) out[i--] = 0;
            ++out[i];
        }
        void add(std::uint32_t x) {
            const std::uint32_t before = base;
            base += x;
            if (before > base) carry();
        }
        void renorm() {
            do {
                out.push_back(static_cast<char>(base >> 24));
                base <<= 8;
            } while ((length <<= 8) < (1u << 24));
        }
        void symbol(Symbols& m, std::uint32_t s) {
            std::uint32_t x;
            if (s == m.n - 1) {
                x = m.dist[s] * (length >> 15);
                add(x);
                length -= x;
            } else {
                length >>= 15;
                x = m.dist[s] * length;
                add(x);
                length = m.dist[s + 1] * length - x;
            }
            if (length < (1u << 24)) renorm();
            ++m.count[s];
            if (--m.until == 0) m.update();
        }
        void bit(Bit& m, std::uint32_t b) {
            const std::uint32_t x = m.p0 * (length >> 13);
            if (b == 0) {
                length = x;
                ++m.zeros;
            } else {
                add(x);
                length -= x;
            }
            if (length < (1u << 24)) renorm();
            if (--m.until == 0) m.update();
        }
        void bits(std::uint32_t n, std::uint32_t v) {
            if (n > 19) {
                bits(16, v & 0xFFFF);
                v >>= 16;
                n -= 16;
            }
            length >>= n;
            add(v * length);
            if (length < (1u << 24)) renorm();
        }
        std::string done() {
            const std::uint32_t before = base;
            bool another = true;
            if (length > 2 * (1u << 24)) {
                base += 1u << 24;
                length = 1u << 23;
            } else {
                base += 1u << 23;
                length = 1u << 15;
                another = false;
            }
            if (before > base) carry();
            renorm();
            out.append(another ? 3 : 2, '\0');
            return out;
        }
    };
    // 32-bit corrector of two contexts: its bit length k, then its value within the range.
    Encoder enc;
    std::vector<Symbols> kModels(2, Symbols(33));
    std::vector<Symbols> corrector;
    for (std::uint32_t k = 1; k <= 32; ++k) corrector.emplace_back(1u << std::min(k, 8u));
    Bit zeroOrOne;
    auto code = [&](std::uint32_t pred, std::uint32_t real, int context) {
        const auto c = static_cast<std::int32_t>(real - pred);
        auto c1 = static_cast<std::uint32_t>(c <= 0 ? -static_cast<std::int64_t>(c) : c - 1);
        std::uint32_t k = 0;
        while (c1) {
            c1 >>= 1;
            ++k;
        }
        enc.symbol(kModels[context], k);
        if (k == 0) {
            enc.bit(zeroOrOne, static_cast<std::uint32_t>(c));
        } else if (k < 32) {
            const auto v = static_cast<std::uint32_t>(
                c < 0 ? static_cast<std::int64_t>(c) + (1ll << k) - 1 : c - 1);
            if (k <= 8) {
                enc.symbol(corrector[k - 1], v);
            } else {
                enc.symbol(corrector[k - 1], v >> (k - 8));
                enc.bits(k - 8, v & ((1u << (k - 8)) - 1));
            }
        }
    };
    std::uint32_t lastPoints = 0, lastBytes = 0;
    for (std::size_t i = 0; i < bytes.size(); ++i) {
        if (variable) {
            code(lastPoints, points[i], 0);
            lastPoints = points[i];
        }
        code(lastBytes, bytes[i], 1);
        lastBytes = bytes[i];
    }
    std::string table(8, '\0');
    const auto count = static_cast<std::uint32_t>(bytes.size());
    for (int b = 0; b < 4; ++b) table[4 + b] = static_cast<char>(count >> (8 * b));
    return table + enc.done();
}

}  // namespace vdbrecon::test
