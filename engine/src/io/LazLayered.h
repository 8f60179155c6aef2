#pragma once
// Private: the item coders the point-wise and the layered LASzip compressors share, and the
// layered compressor's chunk decoder.

#include <cstdint>
#include <cstring>
#include <string>

#include "io/LazDecoder.h"
#include "io/LazEntropy.h"

namespace vdbrecon::detail::laz {

/// GPS time as its 64-bit pattern: up to four interleaved sequences, each predicting its next
/// difference as a multiple of its last (GPSTIME11 version 2; the layered POINT14 version 3
/// drops the "unchanged" code, which its changed-values symbol carries instead).
class GpsTimeDecoder {
public:
    explicit GpsTimeDecoder(bool layered = false)
        : mLayered(layered),
          mCodeFull(layered ? kMulti - kMultiMinus + 1 : kMulti - kMultiMinus + 2),
          mUnchanged(layered ? mCodeFull : kMulti - kMultiMinus + 1),
          mMulti(layered ? kMulti - kMultiMinus + 5 : kMulti - kMultiMinus + 6),
          mZeroDiff(layered ? 5 : 6) {}

    /// Starts from the time bits of the chunk's first point.
    void init(const unsigned char* first) {
        std::memcpy(&mTime[0], first, 8);
        mTime[1] = mTime[2] = mTime[3] = 0;
        mDiff[0] = mDiff[1] = mDiff[2] = mDiff[3] = 0;
        mExtreme[0] = mExtreme[1] = mExtreme[2] = mExtreme[3] = 0;
        mLast = mNext = 0;
    }
    std::int64_t decode(ArithmeticDecoder& dec);

private:
    static constexpr std::int32_t kMulti = 500;
    static constexpr std::int32_t kMultiMinus = -10;

    void startSequence(ArithmeticDecoder& dec);
    void noteExtreme(std::int32_t diff);

    bool mLayered;
    std::uint32_t mCodeFull, mUnchanged;
    SymbolModel mMulti, mZeroDiff;
    IntegerDecoder mCoder{32, 9};
    std::uint64_t mTime[4] = {};
    std::int32_t mDiff[4] = {};
    std::int32_t mExtreme[4] = {};
    std::uint32_t mLast = 0, mNext = 0;
};

/// Three 16-bit colours (RGB12 version 2; RGB14 version 3 per scanner channel).
class RgbDecoder {
public:
    void init(const unsigned char* first) {
        for (int c = 0; c < 3; ++c) mLast[c] = load16(first + 2 * c);
    }
    /// Decodes the next colour into @p out (6 bytes) and makes it the last one.
    void decode(ArithmeticDecoder& dec, unsigned char* out) { decode(dec, out, mLast); }
    /// Decodes against, and updates, @p last: the layered coder of version 3 keeps using the
    /// previous channel's colour after a switch to a channel it has seen before.
    void decode(ArithmeticDecoder& dec, unsigned char* out, std::uint32_t last[3]);

private:
    SymbolModel mUsed{128};
    SymbolModel mDiff[6] = {SymbolModel(256), SymbolModel(256), SymbolModel(256),
                            SymbolModel(256), SymbolModel(256), SymbolModel(256)};
    std::uint32_t mLast[3] = {};
};

/// @brief The layered chunked compressor (LAS 1.4, point formats 6-8): as openChunk().
std::unique_ptr<ChunkDecoder> openLayered(const Layout& layout, const unsigned char* data,
                                          std::size_t bytes, std::uint32_t points,
                                          std::string& error);

}  // namespace vdbrecon::detail::laz
