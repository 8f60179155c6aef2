// LASzip decoding: the layout VLR, the chunk table, and the point-wise chunked compressor
// with its version-2 items (POINT10, GPSTIME11, RGB12, BYTE). The layered compressor of
// LAS 1.4 is in LazLayered.cpp.
#include "io/LazDecoder.h"

#include <algorithm>
#include <array>
#include <memory>

#include "io/LazEntropy.h"
#include "io/LazLayered.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon::detail::laz {

namespace {

// Contexts of the point-wise POINT10 coder by return number r and number of returns n
// (row n, column r): 0-14 for the combinations real files have, 15 and the rest for the
// ones that files with unset or swapped fields produce.
constexpr std::uint8_t kReturnContext[8][8] = {
    {15, 14, 13, 12, 11, 10, 9, 8},  {14, 0, 1, 3, 6, 10, 10, 9},
    {13, 1, 2, 4, 7, 11, 11, 10},    {12, 3, 4, 5, 8, 12, 12, 11},
    {11, 6, 7, 8, 9, 13, 13, 12},    {10, 10, 11, 12, 13, 14, 14, 13},
    {9, 10, 11, 12, 13, 14, 15, 14}, {8, 9, 10, 11, 12, 13, 14, 15},
};

// The height context: how far the return is from the last one, |n - r|.
inline std::uint32_t returnLevel(std::uint32_t n, std::uint32_t r) {
    return n > r ? n - r : r - n;
}

// POINT10 version 2: the 20 bytes of formats 0-5. Which fields changed is one symbol; each
// changed field is coded against the last value in the context of the return; x and y as
// differences predicted by the median of the last five in that context; z against the last
// height at the same return level.
class Point10Decoder {
public:
    void init(const unsigned char* first) {
        std::memcpy(mLast, first, 20);
        mLast[12] = mLast[13] = 0;  // the coder starts from intensity 0
    }

    void decode(ArithmeticDecoder& dec, unsigned char* out) {
        const std::uint32_t changed = dec.decodeSymbol(mChanged);
        if (changed & 32)
            mLast[14] = static_cast<std::uint8_t>(dec.decodeSymbol(mBitByte[mLast[14]]));
        const std::uint32_t r = mLast[14] & 7, n = (mLast[14] >> 3) & 7;
        const std::uint32_t m = kReturnContext[n][r], l = returnLevel(n, r);
        if (changed & 16) {
            mIntensity[m] = static_cast<std::uint16_t>(
                mIntensityCoder.decode(dec, mIntensity[m], m < 3 ? m : 3));
        }
        store16(mLast + 12, mIntensity[m]);
        if (changed & 8) {
            mLast[15] = static_cast<std::uint8_t>(dec.decodeSymbol(mClassification[mLast[15]]));
        }
        if (changed & 4) {
            const std::uint32_t d = dec.decodeSymbol(mScanAngle[(mLast[14] >> 6) & 1]);
            mLast[16] = fold8(static_cast<std::int32_t>(d + mLast[16]));
        }
        if (changed & 2)
            mLast[17] = static_cast<std::uint8_t>(dec.decodeSymbol(mUserData[mLast[17]]));
        if (changed & 1) store16(mLast + 18, mSourceCoder.decode(dec, load16(mLast + 18)));

        const std::int32_t dx = mDx.decode(dec, mMedianX[m].get(), n == 1);
        store32(mLast, wrapAdd(static_cast<std::int32_t>(load32(mLast)), dx));
        mMedianX[m].add(dx);
        std::uint32_t kBits = mDx.k();
        const std::int32_t dy =
            mDy.decode(dec, mMedianY[m].get(), (n == 1) + (kBits < 20 ? kBits & ~1u : 20));
        store32(mLast + 4, wrapAdd(static_cast<std::int32_t>(load32(mLast + 4)), dy));
        mMedianY[m].add(dy);
        kBits = (mDx.k() + mDy.k()) / 2;
        mHeight[l] = mDz.decode(dec, mHeight[l], (n == 1) + (kBits < 18 ? kBits & ~1u : 18));
        store32(mLast + 8, static_cast<std::uint32_t>(mHeight[l]));
        std::memcpy(out, mLast, 20);
    }

private:
    unsigned char mLast[20] = {};
    SymbolModel mChanged{64};
    LazyModels<256, 256> mBitByte, mClassification, mUserData;  // by the last value
    SymbolModel mScanAngle[2] = {SymbolModel(256), SymbolModel(256)};
    IntegerDecoder mIntensityCoder{16, 4};
    IntegerDecoder mSourceCoder{16};
    IntegerDecoder mDx{32, 2}, mDy{32, 22}, mDz{32, 20};
    Median5 mMedianX[16], mMedianY[16];
    std::uint16_t mIntensity[16] = {};
    std::int32_t mHeight[8] = {};
};

}  // namespace

// GPSTIME11 version 2, shared with the layered coder: up to four interleaved time sequences
// (pulses of different flight lines), each predicting its next difference as a multiple of
// its last; a time that fits no sequence starts one from its upper 32 bits.
std::int64_t GpsTimeDecoder::decode(ArithmeticDecoder& dec) {
    // The layered coder has no "unchanged" symbol: its codes are one less.
    const std::uint32_t shift = mLayered ? 1 : 0;
    for (;;) {
        if (mDiff[mLast] == 0) {
            const std::uint32_t multi = dec.decodeSymbol(mZeroDiff) + shift;
            if (multi == 1) {
                mDiff[mLast] = mCoder.decode(dec, 0, 0);
                mTime[mLast] += static_cast<std::uint64_t>(std::int64_t{mDiff[mLast]});
                mExtreme[mLast] = 0;
            } else if (multi == 2) {
                startSequence(dec);
            } else if (multi > 2) {
                mLast = (mLast + multi - 2) & 3;
                continue;
            }
            return static_cast<std::int64_t>(mTime[mLast]);
        }
        const std::uint32_t multi = dec.decodeSymbol(mMulti);
        if (multi == 1) {
            mTime[mLast] +=
                static_cast<std::uint64_t>(std::int64_t{mCoder.decode(dec, mDiff[mLast], 1)});
            mExtreme[mLast] = 0;
        } else if (multi < mUnchanged) {
            std::int32_t diff;
            if (multi == 0) {
                diff = mCoder.decode(dec, 0, 7);
                noteExtreme(diff);
            } else if (multi < kMulti) {
                diff = mCoder.decode(dec, wrapMul(static_cast<std::int32_t>(multi), mDiff[mLast]),
                                     multi < 10 ? 2 : 3);
            } else if (multi == kMulti) {
                diff = mCoder.decode(dec, wrapMul(kMulti, mDiff[mLast]), 4);
                noteExtreme(diff);
            } else {
                const std::int32_t back = kMulti - static_cast<std::int32_t>(multi);
                if (back > kMultiMinus) {
                    diff = mCoder.decode(dec, wrapMul(back, mDiff[mLast]), 5);
                } else {
                    diff = mCoder.decode(dec, wrapMul(kMultiMinus, mDiff[mLast]), 6);
                    noteExtreme(diff);
                }
            }
            mTime[mLast] += static_cast<std::uint64_t>(std::int64_t{diff});
        } else if (multi == mCodeFull) {
            startSequence(dec);
        } else if (multi > mCodeFull) {
            mLast = (mLast + multi - mCodeFull) & 3;
            continue;
        }
        return static_cast<std::int64_t>(mTime[mLast]);
    }
}

void GpsTimeDecoder::startSequence(ArithmeticDecoder& dec) {
    mNext = (mNext + 1) & 3;
    const auto high = static_cast<std::uint32_t>(mCoder.decode(
        dec, static_cast<std::int32_t>(static_cast<std::uint64_t>(mTime[mLast]) >> 32), 8));
    mTime[mNext] = (std::uint64_t(high) << 32) | dec.readInt();
    mLast = mNext;
    mDiff[mLast] = 0;
    mExtreme[mLast] = 0;
}

void GpsTimeDecoder::noteExtreme(std::int32_t diff) {
    if (++mExtreme[mLast] > 3) {
        mDiff[mLast] = diff;
        mExtreme[mLast] = 0;
    }
}

// RGB12 version 2 and RGB14 version 3: which colour bytes changed is one symbol; red's bytes
// are coded against the last red, green's and blue's against the last value moved by red's
// (and green's) change.
void RgbDecoder::decode(ArithmeticDecoder& dec, unsigned char* out, std::uint32_t last[3]) {
    const std::uint32_t used = dec.decodeSymbol(mUsed);
    std::uint32_t rgb[3];
    rgb[0] = (used & 1)
                 ? fold8(static_cast<std::int32_t>(dec.decodeSymbol(mDiff[0]) + (last[0] & 255)))
                 : (last[0] & 255);
    rgb[0] |= (used & 2) ? std::uint32_t(fold8(static_cast<std::int32_t>(
                               dec.decodeSymbol(mDiff[1]) + (last[0] >> 8))))
                               << 8
                         : (last[0] & 0xFF00);
    if (used & 64) {
        std::int32_t diff =
            static_cast<std::int32_t>(rgb[0] & 255) - static_cast<std::int32_t>(last[0] & 255);
        rgb[1] = (used & 4) ? fold8(static_cast<std::int32_t>(dec.decodeSymbol(mDiff[2])) +
                                    clamp8(diff + static_cast<std::int32_t>(last[1] & 255)))
                            : (last[1] & 255);
        if (used & 16) {
            diff = (diff + (static_cast<std::int32_t>(rgb[1] & 255) -
                            static_cast<std::int32_t>(last[1] & 255))) /
                   2;
            rgb[2] = fold8(static_cast<std::int32_t>(dec.decodeSymbol(mDiff[4])) +
                           clamp8(diff + static_cast<std::int32_t>(last[2] & 255)));
        } else {
            rgb[2] = last[2] & 255;
        }
        diff = static_cast<std::int32_t>(rgb[0] >> 8) - static_cast<std::int32_t>(last[0] >> 8);
        rgb[1] |= (used & 8)
                      ? std::uint32_t(fold8(static_cast<std::int32_t>(dec.decodeSymbol(mDiff[3])) +
                                            clamp8(diff + static_cast<std::int32_t>(last[1] >> 8))))
                            << 8
                      : (last[1] & 0xFF00);
        if (used & 32) {
            diff = (diff + (static_cast<std::int32_t>(rgb[1] >> 8) -
                            static_cast<std::int32_t>(last[1] >> 8))) /
                   2;
            rgb[2] |= std::uint32_t(fold8(static_cast<std::int32_t>(dec.decodeSymbol(mDiff[5])) +
                                          clamp8(diff + static_cast<std::int32_t>(last[2] >> 8))))
                      << 8;
        } else {
            rgb[2] |= last[2] & 0xFF00;
        }
    } else {
        rgb[1] = rgb[2] = rgb[0];
    }
    for (int c = 0; c < 3; ++c) {
        last[c] = rgb[c];
        store16(out + 2 * c, rgb[c]);
    }
}

namespace {

// BYTE version 2: each extra byte against its last value, one model per byte.
class BytesDecoder {
public:
    explicit BytesDecoder(std::size_t n) : mLast(n) {
        mModels.reserve(n);
        for (std::size_t i = 0; i < n; ++i) mModels.emplace_back(256);
    }
    void init(const unsigned char* first) { std::memcpy(mLast.data(), first, mLast.size()); }
    void decode(ArithmeticDecoder& dec, unsigned char* out) {
        for (std::size_t i = 0; i < mLast.size(); ++i) {
            mLast[i] = fold8(static_cast<std::int32_t>(mLast[i] + dec.decodeSymbol(mModels[i])));
            out[i] = mLast[i];
        }
    }

private:
    std::vector<unsigned char> mLast;
    std::vector<SymbolModel> mModels;
};

// The point-wise chunked compressor: the chunk's first record raw, then one arithmetic-coded
// stream in which each later point codes its items in order.
class PointwiseChunk final : public ChunkDecoder {
public:
    PointwiseChunk(const Layout& layout, const unsigned char* data, std::size_t bytes,
                   std::uint32_t points)
        : ChunkDecoder(data, recordBytes(layout), points), mLayout(layout), mBytes(bytes) {
        std::size_t at = 0;
        for (const Item& item : layout.items) {
            const unsigned char* first = data + at;
            switch (item.type) {
                case kPoint10:
                    mPoint.init(first);
                    break;
                case kGpsTime11:
                    mGps.init(first);
                    break;
                case kRgb12:
                    mRgb.init(first);
                    break;
                default:
                    mExtra.emplace_back(item.size);
                    mExtra.back().init(first);
                    break;
            }
            at += item.size;
        }
    }

private:
    bool next(unsigned char* r) override {
        if (mDone == 1) mDec.start(mData + mRecord, mData + mBytes);
        std::size_t e = 0, at = 0;
        for (const Item& item : mLayout.items) {
            switch (item.type) {
                case kPoint10:
                    mPoint.decode(mDec, r + at);
                    break;
                case kGpsTime11: {
                    const std::int64_t t = mGps.decode(mDec);
                    std::memcpy(r + at, &t, 8);
                    break;
                }
                case kRgb12:
                    mRgb.decode(mDec, r + at);
                    break;
                default:
                    mExtra[e++].decode(mDec, r + at);
                    break;
            }
            at += item.size;
        }
        return !mDec.overrun();
    }
    std::string problem() const override {
        if (!mDec.overrun()) return {};
        return "its data ends at point " + std::to_string(mDone) + " of " + std::to_string(mPoints);
    }

    const Layout& mLayout;
    std::size_t mBytes;
    ArithmeticDecoder mDec;
    Point10Decoder mPoint;
    GpsTimeDecoder mGps;
    RgbDecoder mRgb;
    std::vector<BytesDecoder> mExtra;
};

}  // namespace

Layout parseLayout(const unsigned char* v, std::size_t bytes, int pointFormat,
                   std::size_t recordLength, const std::filesystem::path& path) {
    const auto fail = [&](const std::string& what) -> InputError {
        return InputError(path, "LAZ: " + what);
    };
    if (bytes < 34)
        throw fail("the 'laszip encoded' VLR has " + std::to_string(bytes) +
                   " bytes, need at least 34");
    Layout layout;
    layout.compressor = load16(v);
    const std::uint16_t coder = load16(v + 2);
    layout.version =
        std::to_string(v[4]) + "." + std::to_string(v[5]) + " r" + std::to_string(load16(v + 6));
    layout.chunkSize = load32(v + 12);
    const std::uint16_t count = load16(v + 32);
    if (bytes < 34 + 6 * std::size_t(count)) {
        throw fail("the 'laszip encoded' VLR lists " + std::to_string(count) + " items in " +
                   std::to_string(bytes) + " bytes");
    }
    if (coder != 0)
        throw fail("unsupported entropy coder " + std::to_string(coder) + " (only 0, arithmetic)");
    if (layout.compressor != 2 && layout.compressor != 3) {
        throw fail("unsupported compressor " + std::to_string(layout.compressor) +
                   (layout.compressor == 1 ? " (point-wise without chunks, LASzip 1.0)" : "") +
                   "; supported: 2 (point-wise chunked) and 3 (layered chunked, LAS 1.4)");
    }
    if (layout.chunkSize == 0) throw fail("chunk size 0");
    for (std::uint16_t i = 0; i < count; ++i) {
        Item item{load16(v + 34 + 6 * i), load16(v + 36 + 6 * i), load16(v + 38 + 6 * i)};
        layout.items.push_back(item);
    }
    const std::string what = "point format " + std::to_string(pointFormat) + " with compressor " +
                             std::to_string(layout.compressor);
    const bool layered = layout.compressor == 3;
    std::size_t sum = 0;
    for (std::size_t i = 0; i < layout.items.size(); ++i) {
        const Item& it = layout.items[i];
        const std::string name = "item " + std::to_string(i) + " (type " + std::to_string(it.type) +
                                 " version " + std::to_string(it.version) + ")";
        auto expect = [&](std::uint16_t size, std::uint16_t version) {
            if (it.size != size)
                throw fail(name + " has size " + std::to_string(it.size) + ", expected " +
                           std::to_string(size));
            if (it.version != version) {
                throw fail(name + ": only version " + std::to_string(version) +
                           " of this item is supported with " + what);
            }
        };
        // Each point format has a fixed order of items; extra bytes come last.
        switch (it.type) {
            case kPoint10:
                if (i != 0 || layered) throw fail(name + " is out of place for " + what);
                expect(20, 2);
                break;
            case kGpsTime11:
                if (layered) throw fail(name + " is out of place for " + what);
                expect(8, 2);
                break;
            case kRgb12:
                if (layered) throw fail(name + " is out of place for " + what);
                expect(6, 2);
                break;
            case kByte:
                if (layered) throw fail(name + " is out of place for " + what);
                if (it.version != 2) throw fail(name + ": only version 2 is supported");
                if (it.size == 0) throw fail(name + " has size 0");
                break;
            case kPoint14:
                if (i != 0 || !layered) throw fail(name + " is out of place for " + what);
                expect(30, 3);
                break;
            case kRgb14:
                if (!layered) throw fail(name + " is out of place for " + what);
                expect(6, 3);
                break;
            case kRgbNir14:
                if (!layered) throw fail(name + " is out of place for " + what);
                expect(8, 3);
                break;
            case kByte14:
                if (!layered) throw fail(name + " is out of place for " + what);
                if (it.version != 3) throw fail(name + ": only version 3 is supported");
                if (it.size == 0) throw fail(name + " has size 0");
                break;
            case kWavePacket13:
            case kWavePacket14:
                throw fail(name +
                           ": waveform packets (point formats 4, 5, 9, 10) are not supported");
            default:
                throw fail(name + ": unknown item type");
        }
        sum += it.size;
    }
    if (layout.items.empty() ||
        (layout.items[0].type != kPoint10 && layout.items[0].type != kPoint14)) {
        throw fail("the items do not start with a point (POINT10 or POINT14)");
    }
    const bool extended = pointFormat >= 6;
    if (extended != layered)
        throw fail(what + " is not a LASzip combination (formats 0-5 use 2, 6-10 use 3)");
    if (sum != recordLength) {
        throw fail("the items cover " + std::to_string(sum) + " bytes of a " +
                   std::to_string(recordLength) + "-byte record");
    }
    return layout;
}

std::size_t recordBytes(const Layout& layout) {
    std::size_t n = 0;
    for (const Item& item : layout.items) n += item.size;
    return n;
}

std::string ChunkDecoder::decode(std::uint32_t n, unsigned char* out) {
    n = std::min(n, mPoints - mDone);
    for (std::uint32_t i = 0; i < n; ++i, ++mDone) {
        unsigned char* r = out + std::size_t(i) * mRecord;
        if (mDone == 0) {
            std::memcpy(r, mData, mRecord);
        } else if (!next(r)) {
            break;
        }
    }
    return problem();
}

std::unique_ptr<ChunkDecoder> openChunk(const Layout& layout, const unsigned char* data,
                                        std::size_t bytes, std::uint32_t points,
                                        std::string& error) {
    error.clear();
    if (points > 0 && bytes < recordBytes(layout)) {
        error = "its data ends inside the first point";
        return nullptr;
    }
    if (layout.compressor == 3) return openLayered(layout, data, bytes, points, error);
    return std::make_unique<PointwiseChunk>(layout, data, bytes, points);
}

std::string decodeChunk(const Layout& layout, const unsigned char* data, std::size_t bytes,
                        std::uint32_t points, unsigned char* out) {
    std::string error;
    const std::unique_ptr<ChunkDecoder> chunk = openChunk(layout, data, bytes, points, error);
    return chunk ? chunk->decode(points, out) : error;
}

bool decodeChunkTable(const unsigned char* data, std::size_t bytes, std::uint32_t count,
                      std::uint32_t chunkSize, std::uint64_t firstChunk,
                      std::vector<Chunk>& chunks) {
    chunks.clear();
    chunks.reserve(count);
    ArithmeticDecoder dec(data, data + bytes);
    IntegerDecoder coder(32, 2);
    std::uint32_t lastPoints = 0, lastBytes = 0;
    std::uint64_t offset = firstChunk;
    for (std::uint32_t i = 0; i < count; ++i) {
        Chunk c;
        if (chunkSize == kVariableChunks) {
            lastPoints = static_cast<std::uint32_t>(
                coder.decode(dec, static_cast<std::int32_t>(lastPoints), 0));
            c.points = lastPoints;
        } else {
            c.points = chunkSize;
        }
        lastBytes =
            static_cast<std::uint32_t>(coder.decode(dec, static_cast<std::int32_t>(lastBytes), 1));
        c.offset = offset;
        c.bytes = lastBytes;
        offset += lastBytes;
        chunks.push_back(c);
        if (dec.overrun()) return false;
    }
    return true;
}

}  // namespace vdbrecon::detail::laz
