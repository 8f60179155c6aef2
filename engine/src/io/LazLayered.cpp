// The layered chunked LASzip compressor of LAS 1.4 (point formats 6-8, items of version 3).
// A chunk holds its first record raw, its point count, the byte size of every layer, then
// the layers: each field group is its own arithmetic-coded stream, so a layer of a field that
// never changes in the chunk is empty. The POINT14 coder keeps one set of models per scanner
// channel (up to four) and switches between them as the channel changes; the other items
// follow it.
#include <algorithm>
#include <array>
#include <memory>
#include <optional>

#include "io/LazLayered.h"

namespace vdbrecon::detail::laz {

namespace {

// Context of x/y prediction by (number of returns n, return number r), six classes.
constexpr std::uint8_t kReturnContext6[16][16] = {
    {0, 1, 2, 3, 4, 5, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5},
    {1, 0, 1, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3},
    {2, 1, 2, 4, 4, 4, 4, 4, 4, 4, 4, 3, 3, 3, 3, 3},
    {3, 3, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {3, 3, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 4, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5},
};

// Context of z prediction: the distance between return number and count, at most 7.
inline std::uint32_t returnLevel8(std::uint32_t n, std::uint32_t r) {
    const std::uint32_t d = n > r ? n - r : r - n;
    return d < 7 ? d : 7;
}

// The fields of a format 6 record that the coder predicts.
struct Point14 {
    std::int32_t x = 0, y = 0, z = 0;
    std::uint16_t intensity = 0;
    std::uint8_t returnNumber = 0, returnCount = 0;
    std::uint8_t classFlags = 0, channel = 0, scanDirection = 0, edge = 0;
    std::uint8_t classification = 0, userData = 0;
    std::int16_t scanAngle = 0;
    std::uint16_t pointSource = 0;
    std::uint64_t gpsTime = 0;
    bool gpsTimeChanged = false;  ///< of this point: a context of the next one

    static Point14 load(const unsigned char* r) {
        Point14 p;
        p.x = static_cast<std::int32_t>(load32(r));
        p.y = static_cast<std::int32_t>(load32(r + 4));
        p.z = static_cast<std::int32_t>(load32(r + 8));
        p.intensity = load16(r + 12);
        p.returnNumber = r[14] & 15;
        p.returnCount = r[14] >> 4;
        p.classFlags = r[15] & 15;
        p.channel = (r[15] >> 4) & 3;
        p.scanDirection = (r[15] >> 6) & 1;
        p.edge = r[15] >> 7;
        p.classification = r[16];
        p.userData = r[17];
        p.scanAngle = static_cast<std::int16_t>(load16(r + 18));
        p.pointSource = load16(r + 20);
        std::memcpy(&p.gpsTime, r + 22, 8);
        return p;
    }
    void store(unsigned char* r) const {
        store32(r, static_cast<std::uint32_t>(x));
        store32(r + 4, static_cast<std::uint32_t>(y));
        store32(r + 8, static_cast<std::uint32_t>(z));
        store16(r + 12, intensity);
        r[14] = static_cast<unsigned char>(returnNumber | (returnCount << 4));
        r[15] = static_cast<unsigned char>(classFlags | (channel << 4) | (scanDirection << 6) |
                                           (edge << 7));
        r[16] = classification;
        r[17] = userData;
        store16(r + 18, static_cast<std::uint16_t>(scanAngle));
        store16(r + 20, pointSource);
        std::memcpy(r + 22, &gpsTime, 8);
    }
};

// The layers of POINT14, in the order of the chunk.
enum Layer { kXY, kZ, kClass, kFlags, kIntensity, kAngle, kUser, kSource, kTime, kLayers };
const char* const kLayerNames[kLayers] = {
    "channel/returns/XY", "Z",         "classification", "flags",   "intensity",
    "scan angle",         "user data", "point source",   "GPS time"};

// One arithmetic-coded layer of a chunk; an empty layer means the field never changes.
struct LayerStream {
    ArithmeticDecoder dec;
    bool present = false;
    const unsigned char* end = nullptr;

    void start(const unsigned char* begin, std::size_t n) {
        present = n != 0;
        end = begin + n;
        if (present) dec.start(begin, end);
    }
};

// Everything POINT14 predicts from, for one scanner channel.
struct ChannelState {
    explicit ChannelState(const Point14& from) : last(from) {
        last.gpsTimeChanged = false;
        for (std::int32_t& z : lastZ) z = from.z;
        for (std::uint16_t& i : lastIntensity) i = from.intensity;
        unsigned char bits[8];
        std::memcpy(bits, &from.gpsTime, 8);
        gps.init(bits);
    }

    Point14 last;
    std::array<SymbolModel, 8> changed{SymbolModel(128), SymbolModel(128), SymbolModel(128),
                                       SymbolModel(128), SymbolModel(128), SymbolModel(128),
                                       SymbolModel(128), SymbolModel(128)};
    SymbolModel channelStep{3};
    LazyModels<16, 16> returnCount, returnNumber;
    SymbolModel returnNumberSameTime{13};
    IntegerDecoder dx{32, 2}, dy{32, 22}, dz{32, 20};
    Median5 medianX[12], medianY[12];
    std::int32_t lastZ[8];
    LazyModels<64, 256> classification;
    LazyModels<64, 64> flags;
    LazyModels<64, 256> userData;
    IntegerDecoder intensity{16, 4};
    std::uint16_t lastIntensity[8];
    IntegerDecoder scanAngle{16, 2};
    IntegerDecoder pointSource{16};
    GpsTimeDecoder gps{true};
};

class Point14Decoder {
public:
    Point14Decoder(const unsigned char* first, LayerStream* layers) : mLayers(layers) {
        const Point14 p = Point14::load(first);
        mCurrent = p.channel;
        mChannels[mCurrent] = std::make_unique<ChannelState>(p);
    }
    std::uint32_t channel() const { return mCurrent; }

    // @return the channel the other items use for this point: the new one after a switch,
    // else 0 (the format's encoder passes 0 when the channel did not change).
    std::uint32_t decode(unsigned char* out) {
        ArithmeticDecoder& xy = mLayers[kXY].dec;
        ChannelState* s = mChannels[mCurrent].get();
        std::uint32_t itemContext = 0;
        const Point14& prev = s->last;
        const std::uint32_t lpr = (prev.returnNumber == 1 ? 1u : 0u) +
                                  (prev.returnNumber >= prev.returnCount ? 2u : 0u) +
                                  (prev.gpsTimeChanged ? 4u : 0u);
        const std::uint32_t changed = xy.decodeSymbol(s->changed[lpr]);
        if (changed & 64) {
            const std::uint32_t step = xy.decodeSymbol(s->channelStep);
            const std::uint32_t next = (mCurrent + step + 1) % 4;
            if (!mChannels[next]) mChannels[next] = std::make_unique<ChannelState>(s->last);
            mCurrent = next;
            itemContext = next;
            s = mChannels[next].get();
            s->last.channel = static_cast<std::uint8_t>(next);
        }
        Point14& p = s->last;
        const bool sourceChanged = changed & 32, timeChanged = changed & 16,
                   angleChanged = changed & 8;
        std::uint32_t n = p.returnCount, r = p.returnNumber;
        if (changed & 4) {
            n = xy.decodeSymbol(s->returnCount[n]);
            p.returnCount = static_cast<std::uint8_t>(n);
        }
        switch (changed & 3) {
            case 0:
                break;
            case 1:
                r = (r + 1) % 16;
                break;
            case 2:
                r = (r + 15) % 16;
                break;
            default:
                if (timeChanged) {
                    r = xy.decodeSymbol(s->returnNumber[r]);
                } else {
                    r = (r + xy.decodeSymbol(s->returnNumberSameTime) + 2) % 16;
                }
                break;
        }
        p.returnNumber = static_cast<std::uint8_t>(r);
        const std::uint32_t m = kReturnContext6[n][r], l = returnLevel8(n, r);
        const std::uint32_t cpr = (r == 1 ? 1u : 0u) + (r >= n ? 2u : 0u);
        const std::uint32_t mt = (m << 1) | (timeChanged ? 1u : 0u);

        const std::int32_t dx = s->dx.decode(xy, s->medianX[mt].get(), n == 1);
        p.x = wrapAdd(p.x, dx);
        s->medianX[mt].add(dx);
        std::uint32_t kBits = s->dx.k();
        const std::int32_t dy =
            s->dy.decode(xy, s->medianY[mt].get(), (n == 1) + (kBits < 20 ? kBits & ~1u : 20));
        p.y = wrapAdd(p.y, dy);
        s->medianY[mt].add(dy);

        if (mLayers[kZ].present) {
            kBits = (s->dx.k() + s->dy.k()) / 2;
            p.z = s->dz.decode(mLayers[kZ].dec, s->lastZ[l],
                               (n == 1) + (kBits < 18 ? kBits & ~1u : 18));
            s->lastZ[l] = p.z;
        }
        if (mLayers[kClass].present) {
            const std::uint32_t c = ((p.classification & 0x1Fu) << 1) + (cpr == 3 ? 1u : 0u);
            p.classification =
                static_cast<std::uint8_t>(mLayers[kClass].dec.decodeSymbol(s->classification[c]));
        }
        if (mLayers[kFlags].present) {
            const std::uint32_t f = (p.edge << 5) | (p.scanDirection << 4) | p.classFlags;
            const std::uint32_t flags = mLayers[kFlags].dec.decodeSymbol(s->flags[f]);
            p.edge = (flags >> 5) & 1;
            p.scanDirection = (flags >> 4) & 1;
            p.classFlags = flags & 15;
        }
        if (mLayers[kIntensity].present) {
            const std::uint32_t i = (cpr << 1) | (timeChanged ? 1u : 0u);
            p.intensity = static_cast<std::uint16_t>(
                s->intensity.decode(mLayers[kIntensity].dec, s->lastIntensity[i], cpr));
            s->lastIntensity[i] = p.intensity;
        }
        if (mLayers[kAngle].present && angleChanged) {
            p.scanAngle = static_cast<std::int16_t>(
                s->scanAngle.decode(mLayers[kAngle].dec, p.scanAngle, timeChanged ? 1 : 0));
        }
        if (mLayers[kUser].present) {
            p.userData = static_cast<std::uint8_t>(
                mLayers[kUser].dec.decodeSymbol(s->userData[p.userData / 4]));
        }
        if (mLayers[kSource].present && sourceChanged) {
            p.pointSource = static_cast<std::uint16_t>(
                s->pointSource.decode(mLayers[kSource].dec, p.pointSource));
        }
        if (mLayers[kTime].present && timeChanged) {
            p.gpsTime = static_cast<std::uint64_t>(s->gps.decode(mLayers[kTime].dec));
        }
        p.store(out);
        p.gpsTimeChanged = timeChanged;
        return itemContext;
    }

private:
    LayerStream* mLayers;
    std::array<std::unique_ptr<ChannelState>, 4> mChannels;
    std::uint32_t mCurrent = 0;
};

// RGB14 (3 words) and RGBNIR14 (4 words) of version 3, per channel. After a switch to a
// channel seen before, version 3 keeps predicting from (and updating) the previous channel's
// last colour while using the new channel's models; a decoder must do the same.
class ColourDecoder {
public:
    ColourDecoder(const unsigned char* first, bool nir, std::uint32_t channel, LayerStream* rgb,
                  LayerStream* nirLayer)
        : mNir(nir), mRgb(rgb), mNirLayer(nirLayer), mCurrent(channel) {
        open(channel, first);
    }

    void decode(std::uint32_t context, unsigned char* out) {
        std::uint32_t* last = mState[mCurrent]->last;
        if (context != mCurrent) {
            mCurrent = context;
            if (!mState[mCurrent]) {
                unsigned char words[8];
                for (int c = 0; c < 4; ++c) store16(words + 2 * c, last[c]);
                open(mCurrent, words);
                last = mState[mCurrent]->last;
            }
        }
        State& s = *mState[mCurrent];
        if (mRgb->present) {
            s.rgb.decode(mRgb->dec, out, last);
        } else {
            for (int c = 0; c < 3; ++c) store16(out + 2 * c, last[c]);
        }
        if (!mNir) return;
        if (mNirLayer->present) {
            ArithmeticDecoder& dec = mNirLayer->dec;
            const std::uint32_t used = dec.decodeSymbol(s.nirUsed);
            std::uint32_t v = (used & 1) ? fold8(static_cast<std::int32_t>(
                                               dec.decodeSymbol(s.nirDiff[0]) + (last[3] & 255)))
                                         : (last[3] & 255);
            v |= (used & 2) ? std::uint32_t(fold8(static_cast<std::int32_t>(
                                  dec.decodeSymbol(s.nirDiff[1]) + (last[3] >> 8))))
                                  << 8
                            : (last[3] & 0xFF00);
            last[3] = v;
        }
        store16(out + 6, last[3]);
    }

private:
    struct State {
        RgbDecoder rgb;
        SymbolModel nirUsed{4};
        SymbolModel nirDiff[2] = {SymbolModel(256), SymbolModel(256)};
        std::uint32_t last[4] = {};
    };
    void open(std::uint32_t channel, const unsigned char* words) {
        mState[channel] = std::make_unique<State>();
        for (int c = 0; c < (mNir ? 4 : 3); ++c) mState[channel]->last[c] = load16(words + 2 * c);
    }

    bool mNir;
    LayerStream* mRgb;
    LayerStream* mNirLayer;
    std::uint32_t mCurrent;
    std::array<std::unique_ptr<State>, 4> mState;
};

// BYTE14 of version 3: each extra byte its own layer, per channel, with the same stale last
// bytes after a switch as the colours.
class ExtraBytesDecoder {
public:
    ExtraBytesDecoder(const unsigned char* first, std::size_t n, std::uint32_t channel,
                      LayerStream* layers)
        : mN(n), mLayers(layers), mCurrent(channel) {
        open(channel, first);
    }
    void decode(std::uint32_t context, unsigned char* out) {
        unsigned char* last = mState[mCurrent]->last.data();
        if (context != mCurrent) {
            mCurrent = context;
            if (!mState[mCurrent]) {
                open(mCurrent, last);
                last = mState[mCurrent]->last.data();
            }
        }
        State& s = *mState[mCurrent];
        for (std::size_t i = 0; i < mN; ++i) {
            if (mLayers[i].present) {
                last[i] = fold8(
                    static_cast<std::int32_t>(last[i] + mLayers[i].dec.decodeSymbol(s.models[i])));
            }
            out[i] = last[i];
        }
    }

private:
    struct State {
        std::vector<SymbolModel> models;
        std::vector<unsigned char> last;
    };
    void open(std::uint32_t channel, const unsigned char* first) {
        auto s = std::make_unique<State>();
        s->models.reserve(mN);
        for (std::size_t i = 0; i < mN; ++i) s->models.emplace_back(256);
        s->last.assign(first, first + mN);
        mState[channel] = std::move(s);
    }

    std::size_t mN;
    LayerStream* mLayers;
    std::uint32_t mCurrent;
    std::array<std::unique_ptr<State>, 4> mState;
};

class LayeredChunk final : public ChunkDecoder {
public:
    // Reads the chunk's header; error() says what is wrong with it, if anything.
    LayeredChunk(const Layout& layout, const unsigned char* data, std::size_t bytes,
                 std::uint32_t points)
        : ChunkDecoder(data, recordBytes(layout), points) {
        std::size_t layerCount = 0;
        for (const Item& item : layout.items) {
            layerCount += item.type == kPoint14    ? kLayers
                          : item.type == kRgb14    ? 1
                          : item.type == kRgbNir14 ? 2
                                                   : item.size;
        }
        if (points <= 1) return;  // a lone point has no layers to read
        std::size_t at = mRecord;
        if (bytes < at + 4 + 4 * layerCount) {
            mError = "its data ends inside its layer sizes";
            return;
        }
        const std::uint32_t count = load32(data + at);
        at += 4;
        if (count != points) {
            mError = "it holds " + std::to_string(count) + " points but the chunk table says " +
                     std::to_string(points);
            return;
        }
        std::vector<std::uint32_t> sizes(layerCount);
        std::uint64_t total = 0;
        for (std::size_t i = 0; i < layerCount; ++i) {
            sizes[i] = load32(data + at + 4 * i);
            total += sizes[i];
        }
        at += 4 * layerCount;
        if (total > bytes - at) {
            mError = "its layers need " + std::to_string(total) + " bytes but " +
                     std::to_string(bytes - at) + " remain";
            return;
        }
        mLayers.resize(layerCount);
        for (std::size_t i = 0; i < layerCount; ++i) {
            mLayers[i].start(data + at, sizes[i]);
            at += sizes[i];
        }
        if (!mLayers[kXY].present) {
            mError = "its channel/returns/XY layer is empty";
            return;
        }
        // The items in order, each from its first layer and its bytes of the first record.
        mPoint.emplace(data, mLayers.data());
        std::size_t offset = 0, layer = 0;
        for (const Item& item : layout.items) {
            const unsigned char* first = data + offset;
            if (item.type == kPoint14) {
                layer += kLayers;
            } else if (item.type == kRgb14 || item.type == kRgbNir14) {
                const bool nir = item.type == kRgbNir14;
                mColour.emplace(first, nir, mPoint->channel(), &mLayers[layer],
                                nir ? &mLayers[layer + 1] : nullptr);
                mColourAt = offset;
                layer += nir ? 2 : 1;
            } else {
                mExtra.emplace_back(first, item.size, mPoint->channel(), &mLayers[layer]);
                mExtraAt.push_back(offset);
                layer += item.size;
            }
            offset += item.size;
        }
    }

    const std::string& error() const { return mError; }

private:
    bool next(unsigned char* r) override {
        const std::uint32_t context = mPoint->decode(r);
        if (mColour) mColour->decode(context, r + mColourAt);
        for (std::size_t e = 0; e < mExtra.size(); ++e) mExtra[e].decode(context, r + mExtraAt[e]);
        return !mLayers[kXY].dec.overrun();  // the others are checked at the end
    }
    std::string problem() const override {
        for (std::size_t i = 0; i < mLayers.size(); ++i) {
            if (mLayers[i].present && mLayers[i].dec.overrun()) {
                return std::string("its ") +
                       (i < kLayers ? kLayerNames[i] : "colour or extra-byte") +
                       " layer ends before point " + std::to_string(mDone) + " of " +
                       std::to_string(mPoints);
            }
        }
        return {};
    }

    std::string mError;
    std::vector<LayerStream> mLayers;
    std::optional<Point14Decoder> mPoint;
    std::optional<ColourDecoder> mColour;
    std::size_t mColourAt = 0;
    std::vector<ExtraBytesDecoder> mExtra;
    std::vector<std::size_t> mExtraAt;
};

}  // namespace

std::unique_ptr<ChunkDecoder> openLayered(const Layout& layout, const unsigned char* data,
                                          std::size_t bytes, std::uint32_t points,
                                          std::string& error) {
    auto chunk = std::make_unique<LayeredChunk>(layout, data, bytes, points);
    if (!chunk->error().empty()) {
        error = chunk->error();
        return nullptr;
    }
    return chunk;
}

}  // namespace vdbrecon::detail::laz
