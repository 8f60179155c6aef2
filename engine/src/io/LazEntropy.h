#pragma once
// Private: the entropy decoding LASzip builds on. An adaptive arithmetic decoder with 32-bit
// interval arithmetic (A. Said, "Introduction to arithmetic coding: theory and practice",
// HP Labs HPL-2004-76, as LASzip uses it), its adaptive bit and multi-symbol models, and
// LASzip's integer corrector coding: a corrector's bit length k as a symbol, then its value
// within [-(2^k - 1), 2^k], the top bits modelled and the rest raw.
//
// Every constant and update rule here is part of the format: a decoder that differs in one
// rounding decodes garbage. Arithmetic on coordinates wraps modulo 2^32 as the format does.

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

namespace vdbrecon::detail::laz {

/// Adaptive model of one binary decision.
class BitModel {
public:
    static constexpr std::uint32_t kLengthShift = 13;
    static constexpr std::uint32_t kMaxCount = 1u << kLengthShift;

    BitModel() { reset(); }
    void reset() {
        mZeros = 1;
        mTotal = 2;
        mZeroProb = 1u << (kLengthShift - 1);
        mCycle = mUntilUpdate = 4;
    }

private:
    friend class ArithmeticDecoder;
    void update() {
        if ((mTotal += mCycle) > kMaxCount) {
            mTotal = (mTotal + 1) >> 1;
            mZeros = (mZeros + 1) >> 1;
            if (mZeros == mTotal) ++mTotal;
        }
        const std::uint32_t scale = 0x80000000u / mTotal;
        mZeroProb = (mZeros * scale) >> (31 - kLengthShift);
        mCycle = (5 * mCycle) >> 2;
        if (mCycle > 64) mCycle = 64;
        mUntilUpdate = mCycle;
    }

    std::uint32_t mZeros, mTotal, mZeroProb, mCycle, mUntilUpdate;
};

/// Adaptive model of a symbol in [0, n), 2 <= n <= 2048; alphabets over 16 symbols keep a
/// table that narrows the search for a symbol to a few entries.
class SymbolModel {
public:
    static constexpr std::uint32_t kLengthShift = 15;
    static constexpr std::uint32_t kMaxCount = 1u << kLengthShift;

    explicit SymbolModel(std::uint32_t symbols) : mSymbols(symbols), mLast(symbols - 1) {
        if (symbols > 16) {
            std::uint32_t bits = 3;
            while (symbols > (1u << (bits + 2))) ++bits;
            mTableSize = 1u << bits;
            mTableShift = kLengthShift - bits;
            mTable.resize(mTableSize + 2);
        }
        mDistribution.resize(symbols);
        mCounts.resize(symbols);
        reset();
    }

    void reset() {
        mTotalCount = 0;
        mCycle = mSymbols;
        std::fill(mCounts.begin(), mCounts.end(), 1u);
        update();
        mUntilUpdate = mCycle = (mSymbols + 6) >> 1;
    }

private:
    friend class ArithmeticDecoder;
    void update() {
        if ((mTotalCount += mCycle) > kMaxCount) {
            mTotalCount = 0;
            for (std::uint32_t& c : mCounts) mTotalCount += (c = (c + 1) >> 1);
        }
        const std::uint32_t scale = 0x80000000u / mTotalCount;
        std::uint32_t sum = 0;
        if (mTableSize == 0) {
            for (std::uint32_t k = 0; k < mSymbols; ++k) {
                mDistribution[k] = (scale * sum) >> (31 - kLengthShift);
                sum += mCounts[k];
            }
        } else {
            std::uint32_t s = 0;
            for (std::uint32_t k = 0; k < mSymbols; ++k) {
                mDistribution[k] = (scale * sum) >> (31 - kLengthShift);
                sum += mCounts[k];
                const std::uint32_t w = mDistribution[k] >> mTableShift;
                while (s < w) mTable[++s] = k - 1;
            }
            mTable[0] = 0;
            while (s <= mTableSize) mTable[++s] = mSymbols - 1;
        }
        mCycle = (5 * mCycle) >> 2;
        const std::uint32_t maxCycle = (mSymbols + 6) << 3;
        if (mCycle > maxCycle) mCycle = maxCycle;
        mUntilUpdate = mCycle;
    }

    std::uint32_t mSymbols, mLast;
    std::uint32_t mTableSize = 0, mTableShift = 0;
    std::vector<std::uint32_t> mDistribution, mCounts, mTable;
    std::uint32_t mTotalCount = 0, mCycle = 0, mUntilUpdate = 0;
};

// Models created on first use, @p Symbols symbols each, indexed by a context (a previous
// value, say); most chunks use a handful of the N.
template <std::size_t N, std::uint32_t Symbols>
class LazyModels {
public:
    SymbolModel& operator[](std::size_t i) {
        auto& m = mModels[i];
        if (!m) m = std::make_unique<SymbolModel>(Symbols);
        return *m;
    }

private:
    std::array<std::unique_ptr<SymbolModel>, N> mModels;
};

/// Decodes from a byte range; reading past its end yields zeros and sets overrun(), so that
/// corrupt data can never read outside the buffer and is reported by the caller.
class ArithmeticDecoder {
public:
    static constexpr std::uint32_t kMinLength = 0x01000000u;
    static constexpr std::uint32_t kMaxLength = 0xFFFFFFFFu;

    ArithmeticDecoder() = default;
    ArithmeticDecoder(const unsigned char* begin, const unsigned char* end) { start(begin, end); }

    void start(const unsigned char* begin, const unsigned char* end) {
        mNext = begin;
        mEnd = end;
        mOverrun = false;
        mLength = kMaxLength;
        mValue = 0;
        for (int i = 0; i < 4; ++i) mValue = (mValue << 8) | byte();
    }

    bool overrun() const { return mOverrun; }

    std::uint32_t decodeBit(BitModel& m) {
        const std::uint32_t x = m.mZeroProb * (mLength >> BitModel::kLengthShift);
        const std::uint32_t bit = mValue >= x;
        if (bit == 0) {
            mLength = x;
            ++m.mZeros;
        } else {
            mValue -= x;
            mLength -= x;
        }
        if (mLength < kMinLength) renormalize();
        if (--m.mUntilUpdate == 0) m.update();
        return bit;
    }

    std::uint32_t decodeSymbol(SymbolModel& m) {
        std::uint32_t n, sym, x, y = mLength;
        if (m.mTableSize != 0) {
            const std::uint32_t dv = mValue / (mLength >>= SymbolModel::kLengthShift);
            // Coded data keeps value below length, so t <= the table size; corrupt data need
            // not (its first four bytes may all be 0xFF), and must not index past the table.
            const std::uint32_t t = std::min(dv >> m.mTableShift, m.mTableSize);
            sym = m.mTable[t];
            n = m.mTable[t + 1] + 1;
            while (n > sym + 1) {
                const std::uint32_t k = (sym + n) >> 1;
                if (m.mDistribution[k] > dv) {
                    n = k;
                } else {
                    sym = k;
                }
            }
            x = m.mDistribution[sym] * mLength;
            if (sym != m.mLast) y = m.mDistribution[sym + 1] * mLength;
        } else {
            x = sym = 0;
            mLength >>= SymbolModel::kLengthShift;
            n = m.mSymbols;
            std::uint32_t k = n >> 1;
            do {
                const std::uint32_t z = mLength * m.mDistribution[k];
                if (z > mValue) {
                    n = k;
                    y = z;
                } else {
                    sym = k;
                    x = z;
                }
            } while ((k = (sym + n) >> 1) != sym);
        }
        mValue -= x;
        mLength = y - x;
        if (mLength < kMinLength) renormalize();
        ++m.mCounts[sym];
        if (--m.mUntilUpdate == 0) m.update();
        return sym;
    }

    /// @p bits raw bits, 1 <= bits <= 32.
    std::uint32_t readBits(std::uint32_t bits) {
        if (bits > 19) {
            const std::uint32_t low = readShort();
            return (readBits(bits - 16) << 16) | low;
        }
        const std::uint32_t sym = mValue / (mLength >>= bits);
        mValue -= mLength * sym;
        if (mLength < kMinLength) renormalize();
        return sym;
    }
    std::uint32_t readShort() {
        const std::uint32_t sym = mValue / (mLength >>= 16);
        mValue -= mLength * sym;
        if (mLength < kMinLength) renormalize();
        return sym & 0xFFFFu;
    }
    std::uint32_t readInt() {
        const std::uint32_t low = readShort();
        return (readShort() << 16) | low;
    }

private:
    std::uint32_t byte() {
        if (mNext < mEnd) return *mNext++;
        mOverrun = true;
        return 0;
    }
    void renormalize() {
        do {
            mValue = (mValue << 8) | byte();
        } while ((mLength <<= 8) < kMinLength);
    }

    const unsigned char* mNext = nullptr;
    const unsigned char* mEnd = nullptr;
    bool mOverrun = false;
    std::uint32_t mValue = 0, mLength = kMaxLength;
};

/// LASzip's integer decompressor: a value is a prediction plus a corrector of @p bits bits
/// (wrapping within 2^bits), the corrector's length chosen from one of @p contexts models.
class IntegerDecoder {
public:
    explicit IntegerDecoder(std::uint32_t bits = 16, std::uint32_t contexts = 1,
                            std::uint32_t bitsHigh = 8)
        : mBitsHigh(bitsHigh) {
        if (bits > 0 && bits < 32) {
            mCorrBits = bits;
            mCorrRange = 1u << bits;
            mCorrMin = -static_cast<std::int32_t>(mCorrRange / 2);
        } else {
            mCorrBits = 32;
            mCorrRange = 0;
            mCorrMin = INT32_MIN;
        }
        mBits.reserve(contexts);
        for (std::uint32_t i = 0; i < contexts; ++i) mBits.emplace_back(mCorrBits + 1);
        mCorrector.reserve(mCorrBits + 1);
        mCorrector.emplace_back(2);  // unused slot 0: k = 0 uses the bit model
        for (std::uint32_t i = 1; i <= mCorrBits; ++i) {
            mCorrector.emplace_back(1u << (i <= mBitsHigh ? i : mBitsHigh));
        }
    }

    /// The prediction plus the next corrector, wrapped into the value range.
    std::int32_t decode(ArithmeticDecoder& dec, std::int32_t pred, std::uint32_t context = 0) {
        std::int64_t real = static_cast<std::int64_t>(pred) + readCorrector(dec, mBits[context]);
        if (mCorrRange != 0) {
            if (real < 0) {
                real += mCorrRange;
            } else if (real >= static_cast<std::int64_t>(mCorrRange)) {
                real -= mCorrRange;
            }
        }
        return static_cast<std::int32_t>(static_cast<std::uint32_t>(real));
    }

    /// The bit length of the last corrector (a context for the next coordinate).
    std::uint32_t k() const { return mK; }

private:
    std::int32_t readCorrector(ArithmeticDecoder& dec, SymbolModel& bitsModel) {
        mK = dec.decodeSymbol(bitsModel);
        if (mK == 0) return static_cast<std::int32_t>(dec.decodeBit(mCorrector0));
        if (mK >= 32) return mCorrMin;
        std::uint32_t c = dec.decodeSymbol(mCorrector[mK]);
        if (mK > mBitsHigh) {
            const std::uint32_t low = mK - mBitsHigh;
            c = (c << low) | dec.readBits(low);
        }
        // c is in [0, 2^k): the upper half maps to [2^(k-1) + 1, 2^k], the lower half to
        // [-(2^k - 1), -2^(k-1)].
        if (c >= (1u << (mK - 1))) return static_cast<std::int32_t>(c + 1);
        return static_cast<std::int32_t>(static_cast<std::int64_t>(c) - ((1ll << mK) - 1));
    }

    std::uint32_t mBitsHigh;
    std::uint32_t mCorrBits = 0, mCorrRange = 0;
    std::int32_t mCorrMin = 0;
    std::uint32_t mK = 0;
    std::vector<SymbolModel> mBits;
    BitModel mCorrector0;
    std::vector<SymbolModel> mCorrector;
};

/// Median of the last five values (LASzip's running predictor of coordinate differences).
class Median5 {
public:
    std::int32_t get() const { return mV[2]; }
    void add(std::int32_t v) {
        if (mHigh) {
            if (v < mV[2]) {
                mV[4] = mV[3];
                mV[3] = mV[2];
                if (v < mV[0]) {
                    mV[2] = mV[1];
                    mV[1] = mV[0];
                    mV[0] = v;
                } else if (v < mV[1]) {
                    mV[2] = mV[1];
                    mV[1] = v;
                } else {
                    mV[2] = v;
                }
            } else {
                if (v < mV[3]) {
                    mV[4] = mV[3];
                    mV[3] = v;
                } else {
                    mV[4] = v;
                }
                mHigh = false;
            }
        } else {
            if (mV[2] < v) {
                mV[0] = mV[1];
                mV[1] = mV[2];
                if (mV[4] < v) {
                    mV[2] = mV[3];
                    mV[3] = mV[4];
                    mV[4] = v;
                } else if (mV[3] < v) {
                    mV[2] = mV[3];
                    mV[3] = v;
                } else {
                    mV[2] = v;
                }
            } else {
                if (mV[1] < v) {
                    mV[0] = mV[1];
                    mV[1] = v;
                } else {
                    mV[0] = v;
                }
                mHigh = true;
            }
        }
    }

private:
    std::int32_t mV[5] = {0, 0, 0, 0, 0};
    bool mHigh = true;
};

/// Byte arithmetic of the format: sums fold into [0, 255], predictions clamp into it.
inline std::uint8_t fold8(std::int32_t v) {
    return static_cast<std::uint8_t>(v);
}
inline std::uint8_t clamp8(std::int32_t v) {
    return static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
}
inline std::int32_t wrapAdd(std::int32_t a, std::int32_t b) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) + static_cast<std::uint32_t>(b));
}
inline std::int32_t wrapMul(std::int32_t a, std::int32_t b) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
}

inline std::uint16_t load16(const unsigned char* p) {
    return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t load32(const unsigned char* p) {
    std::uint32_t v;
    std::memcpy(&v, p, 4);
    return v;  // little-endian hosts only, as the rest of the readers
}
inline void store16(unsigned char* p, std::uint32_t v) {
    p[0] = static_cast<unsigned char>(v);
    p[1] = static_cast<unsigned char>(v >> 8);
}
inline void store32(unsigned char* p, std::uint32_t v) {
    std::memcpy(p, &v, 4);
}

}  // namespace vdbrecon::detail::laz
