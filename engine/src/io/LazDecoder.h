#pragma once
// Private: a LASzip decoder (LAZ and COPC point data), written from the LASzip format's
// description (M. Isenburg, "LASzip: lossless compression of LiDAR data", PE&RS 2013, and the
// LAZ 1.4 specification). It turns one compressed chunk back into the uncompressed LAS point
// records it came from, byte for byte, so that the LAS reader's field extraction serves both.
//
// Supported: the point-wise chunked compressor (2) with items POINT10, GPSTIME11, RGB12 and
// BYTE of version 2 (point formats 0-3 and extra bytes), and the layered chunked compressor (3)
// with POINT14, RGB14, RGBNIR14 and BYTE14 of version 3 (point formats 6-8, LAS 1.4). Chunks
// are independent: each is decoded on its own, so that a reader can decode several at once.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace vdbrecon::detail::laz {

/// LASzip item types (the "laszip encoded" VLR's item records).
enum ItemType : std::uint16_t {
    kByte = 0,
    kPoint10 = 6,
    kGpsTime11 = 7,
    kRgb12 = 8,
    kWavePacket13 = 9,
    kPoint14 = 10,
    kRgb14 = 11,
    kRgbNir14 = 12,
    kWavePacket14 = 13,
    kByte14 = 14,
};

struct Item {
    std::uint16_t type = 0;
    std::uint16_t size = 0;     ///< bytes of the record this item covers
    std::uint16_t version = 0;  ///< the item's coder version
};

/// What the "laszip encoded" VLR (user id "laszip encoded", record 22204) says.
struct Layout {
    std::uint16_t compressor = 0;  ///< 2: point-wise chunked, 3: layered chunked
    std::uint32_t chunkSize = 0;   ///< points per chunk; 0xFFFFFFFF: variable, in the table
    std::vector<Item> items;
    std::string version;  ///< "major.minor rREV" of the LASzip that wrote it
};

constexpr std::uint32_t kVariableChunks = 0xFFFFFFFFu;

/// @brief Bytes of an uncompressed record: the sum of the items' sizes.
std::size_t recordBytes(const Layout& layout);

/// @brief Parses and checks a "laszip encoded" VLR payload against the header's point format
/// and record length.
/// @throw InputError naming @p path for a malformed VLR, an unsupported compressor, item or
/// item version, or items that do not add up to the record length.
Layout parseLayout(const unsigned char* payload, std::size_t bytes, int pointFormat,
                   std::size_t recordLength, const std::filesystem::path& path);

/// Decodes one chunk, in as many steps as the caller likes, so that a chunk of any size is
/// decoded in bounded memory. Chunks are independent: several may be decoded concurrently,
/// each by its own ChunkDecoder.
class ChunkDecoder {
public:
    virtual ~ChunkDecoder() = default;
    /// @brief Decodes the chunk's next @p n points (at most those left) into @p out, which
    /// must hold n × (sum of the items' sizes) bytes: the uncompressed LAS records.
    /// @return an empty string, or what is wrong with the chunk (its data ends before its
    /// points do); the caller names the file and the chunk.
    std::string decode(std::uint32_t n, unsigned char* out);

protected:
    ChunkDecoder(const unsigned char* data, std::size_t record, std::uint32_t points)
        : mData(data), mRecord(record), mPoints(points) {}
    /// Decodes point mDone (never the first, which is stored raw) into @p record.
    /// @return false when the data ran out (the rest of the call is then skipped).
    virtual bool next(unsigned char* record) = 0;
    /// What ran out, if anything: empty while the data lasts.
    virtual std::string problem() const = 0;

    const unsigned char* mData;
    std::size_t mRecord;
    std::uint32_t mPoints, mDone = 0;
};

/// @brief Starts decoding the chunk of @p points points held in @p bytes bytes at @p data
/// (which must outlive the decoder).
/// @return the decoder, or null with @p error set when the chunk's own header (first point,
/// point count, layer sizes) is malformed.
std::unique_ptr<ChunkDecoder> openChunk(const Layout& layout, const unsigned char* data,
                                        std::size_t bytes, std::uint32_t points,
                                        std::string& error);

/// @brief The whole chunk at once into @p out (points × record bytes); as openChunk() and
/// ChunkDecoder::decode().
std::string decodeChunk(const Layout& layout, const unsigned char* data, std::size_t bytes,
                        std::uint32_t points, unsigned char* out);

/// One entry of the chunk table.
struct Chunk {
    std::uint64_t offset = 0;  ///< file offset of the chunk's first byte
    std::uint64_t bytes = 0;   ///< compressed size
    std::uint32_t points = 0;
};

/// @brief Decodes the chunk table's entries (the bytes after its 8-byte header of version and
/// count) into @p chunks: @p count chunks starting at file offset @p firstChunk, with
/// @p chunkSize points each unless the layout's chunks are variable.
/// @return false when the table's data ends before its entries do.
bool decodeChunkTable(const unsigned char* data, std::size_t bytes, std::uint32_t count,
                      std::uint32_t chunkSize, std::uint64_t firstChunk,
                      std::vector<Chunk>& chunks);

}  // namespace vdbrecon::detail::laz
