// LAS 1.0–1.4 point reader (ASPRS LAS specification R15), point data record formats 0–10,
// and LAZ / COPC (LASzip-compressed LAS), decoded chunk by chunk and several chunks at once.
// Integer coordinates are scaled and offset in double; extra bytes after the standard
// fields of a record are skipped; waveform data and extended VLRs are ignored.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <set>
#include <string_view>

#include "io/FormatReaders.h"
#include "io/LazDecoder.h"
#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/Error.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon::detail {

namespace {

constexpr std::size_t kHeader12Bytes = 227;  // LAS 1.0–1.2 public header block
constexpr std::size_t kHeader14Bytes = 375;  // LAS 1.4 public header block

// Standard record size per point format, and where RGB starts (0: no colour).
constexpr std::uint16_t kRecordBytes[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
constexpr std::uint16_t kRgbOffset[11] = {0, 0, 20, 28, 0, 28, 0, 30, 30, 0, 30};

struct LasHeader {
    int versionMajor = 0, versionMinor = 0;
    std::uint16_t headerSize = 0;
    std::uint32_t pointOffset = 0;
    std::uint32_t vlrCount = 0;
    int pointFormat = 0;
    std::uint16_t recordLength = 0;
    std::uint64_t pointCount = 0;
    std::uint32_t legacyCount = 0;
    Vec3d scale{}, offset{}, min{}, max{};
    bool compressed = false;  ///< LASzip marks LAZ by bits 7 and 6 of the point format
};

// COPC's info VLR (user id "copc", record 1): the octree's root cube and its first
// hierarchy page.
struct CopcInfo {
    Vec3d center{};
    double halfSize = 0;
    std::uint64_t rootOffset = 0, rootBytes = 0;
};

constexpr std::size_t kVlrHeaderBytes = 54;
constexpr std::size_t kCopcInfoBytes = 160;
constexpr std::size_t kCopcEntryBytes = 32;
constexpr std::uint16_t kLaszipRecordId = 22204;

std::string formatDouble(double v) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.12g", v);
    return buf;
}

std::string formatVec(const Vec3d& v) {
    return formatDouble(v[0]) + " " + formatDouble(v[1]) + " " + formatDouble(v[2]);
}

// LAZ point data: the chunk table, and the chunks decoded in groups. A group's chunks are
// read one after the other (the file is sequential, and only the caller's thread touches it)
// and decoded in parallel; while the caller consumes one group, the next one decodes in the
// background, so the caller's own work overlaps decoding. A chunk of more than the step
// (kLazStepPoints) is decoded alone, a step at a time, so memory stays bounded whatever the
// chunk table says. Output never depends on the thread count: chunks are independent and land
// in file order.
class LazPoints {
public:
    // A group holds at most kGroupPoints records, and two groups are in memory at once: with
    // 34-byte records (format 3), 140 MB at most, whatever the file's size.
    static constexpr std::uint64_t kGroupPoints = 1u << 21;

    LazPoints(InputFile& file, const LasHeader& hd, laz::Layout layout,
              std::uint32_t stepPoints = kLazStepPoints)
        : mFile(file), mHeader(hd), mLayout(std::move(layout)), mStepPoints(stepPoints) {
        readChunkTable();
        mTotalChunks = mChunks.size();
    }

    /// Keeps only the chunks of the COPC octree nodes that meet @p box, in file order.
    void selectCopcNodes(const CopcInfo& copc, const BBoxd& box) {
        std::map<std::uint64_t, std::size_t> byOffset;
        for (std::size_t i = 0; i < mChunks.size(); ++i) byOffset[mChunks[i].offset] = i;
        std::vector<char> picked(mChunks.size(), 0);
        std::vector<std::pair<std::uint64_t, std::uint64_t>> pages{
            {copc.rootOffset, copc.rootBytes}};
        std::set<std::uint64_t> seen;
        std::uint64_t pageBytes = 0;
        std::vector<unsigned char> page;
        while (!pages.empty()) {
            const auto [at, bytes] = pages.back();
            pages.pop_back();
            const std::string where = "COPC hierarchy page at byte offset " + std::to_string(at);
            // Pages of a valid hierarchy neither repeat nor overlap: a page listed twice
            // (a cycle would never end), or pages of more bytes than the file, are corrupt.
            if (!seen.insert(at).second) fail(where + ": the page is listed twice");
            if ((pageBytes += bytes) > mFile.size()) {
                fail(where + ": the pages hold more bytes than the file");
            }
            if (bytes % kCopcEntryBytes != 0 || at > mFile.size() || bytes > mFile.size() - at) {
                fail(where + ": " + std::to_string(bytes) +
                     " bytes, not whole 32-byte entries inside the file");
            }
            page.resize(static_cast<std::size_t>(bytes));
            mFile.seek(at);
            mFile.readExact(page.data(), page.size(), "a COPC hierarchy page");
            for (std::size_t e = 0; e < page.size(); e += kCopcEntryBytes) {
                const unsigned char* p = page.data() + e;
                const auto level = loadLittle<std::int32_t>(p);
                const std::int32_t key[3] = {loadLittle<std::int32_t>(p + 4),
                                             loadLittle<std::int32_t>(p + 8),
                                             loadLittle<std::int32_t>(p + 12)};
                const auto offset = loadLittle<std::uint64_t>(p + 16);
                const auto size = loadLittle<std::int32_t>(p + 24);
                const auto count = loadLittle<std::int32_t>(p + 28);
                if (level < 0 || level > 30 || key[0] < 0 || key[1] < 0 || key[2] < 0 ||
                    key[0] >> level || key[1] >> level || key[2] >> level) {
                    fail(where + ": entry " + std::to_string(e / kCopcEntryBytes) +
                         " has an impossible octree key");
                }
                // The node's cube: the root's, split level times.
                const double side = 2 * copc.halfSize / double(1 << level);
                bool meets = true;
                for (int a = 0; a < 3; ++a) {
                    const double lo = copc.center[a] - copc.halfSize + key[a] * side;
                    meets = meets && lo <= box.max[a] && lo + side >= box.min[a];
                }
                if (!meets) continue;
                if (count == -1) {
                    pages.emplace_back(offset, static_cast<std::uint64_t>(std::max(size, 0)));
                } else if (count > 0) {
                    const auto it = byOffset.find(offset);
                    if (it == byOffset.end() || mChunks[it->second].bytes != std::uint64_t(size) ||
                        mChunks[it->second].points != std::uint32_t(count)) {
                        fail(where + ": entry " + std::to_string(e / kCopcEntryBytes) + " (" +
                             std::to_string(count) + " points, " + std::to_string(size) +
                             " bytes at byte offset " + std::to_string(offset) +
                             ") is no chunk of the chunk table");
                    }
                    picked[it->second] = 1;
                }
            }
        }
        std::vector<laz::Chunk> kept;
        for (std::size_t i = 0; i < mChunks.size(); ++i) {
            if (picked[i]) kept.push_back(mChunks[i]);
        }
        mChunks = std::move(kept);
    }

    std::size_t totalChunks() const { return mTotalChunks; }
    ~LazPoints() { mTasks.wait(); }
    LazPoints(const LazPoints&) = delete;
    LazPoints& operator=(const LazPoints&) = delete;

    std::size_t chunkCount() const { return mChunks.size(); }

    // Up to @p n records, pointing into a buffer valid until the next call; 0 at the end.
    std::size_t next(std::size_t n, const unsigned char*& records) {
        if (mPos == mCount && !refill()) return 0;
        n = std::min(n, mCount - mPos);
        records = mRecords->data() + mPos * mHeader.recordLength;
        mPos += n;
        return n;
    }

private:
    [[noreturn]] void fail(const std::string& what) const {
        throw InputError(mFile.path(), "LAZ: " + what);
    }
    [[noreturn]] void failChunk(std::size_t i, const std::string& what) const {
        fail("chunk " + std::to_string(i) + " of " + std::to_string(mChunks.size()) +
             " (byte offset " + std::to_string(mChunks[i].offset) + ", " +
             std::to_string(mChunks[i].bytes) + " bytes, " + std::to_string(mChunks[i].points) +
             " points): " + what);
    }

    void readChunkTable() {
        const std::uint64_t size = mFile.size();
        const std::uint64_t first = std::uint64_t(mHeader.pointOffset) + 8;
        if (first > size) fail("the file ends before its point data starts");
        mFile.seek(mHeader.pointOffset);
        unsigned char b[8];
        mFile.readExact(b, 8, "the LAZ chunk table offset");
        auto table = loadLittle<std::int64_t>(b);
        if (table == -1) {  // a streaming writer puts the offset at the very end
            mFile.seek(size - 8);
            mFile.readExact(b, 8, "the LAZ chunk table offset at the end of the file");
            table = loadLittle<std::int64_t>(b);
        }
        if (mHeader.pointCount == 0) return;
        if (table == std::int64_t(mHeader.pointOffset)) {
            fail("no chunk table: the writer was interrupted before it wrote one");
        }
        if (table < std::int64_t(first) ||
            std::uint64_t(table) > size - std::min<std::uint64_t>(size, 8)) {
            fail("the chunk table offset " + std::to_string(table) + " lies outside the file's " +
                 std::to_string(first) + " to " + std::to_string(size) +
                 " bytes (a truncated or corrupt file)");
        }
        const auto tableAt = static_cast<std::uint64_t>(table);
        mFile.seek(tableAt);
        mFile.readExact(b, 8, "the LAZ chunk table header");
        const auto version = loadLittle<std::uint32_t>(b);
        const auto count = loadLittle<std::uint32_t>(b + 4);
        const std::string where = "chunk table at byte offset " + std::to_string(tableAt);
        if (version != 0) fail(where + ": unsupported version " + std::to_string(version));
        // Every chunk has at least one byte, and at least one point: a count above either
        // is corrupt (and must not size an allocation).
        if (count == 0 || count > tableAt - first || count > mHeader.pointCount) {
            fail(where + ": " + std::to_string(count) + " chunks cannot hold " +
                 std::to_string(mHeader.pointCount) + " points in " +
                 std::to_string(tableAt - first) + " bytes");
        }
        const bool variable = mLayout.chunkSize == laz::kVariableChunks;
        if (!variable) {
            const std::uint64_t need =
                (mHeader.pointCount + mLayout.chunkSize - 1) / mLayout.chunkSize;
            if (count != need) {
                fail(where + ": " + std::to_string(count) + " chunks, but " +
                     std::to_string(mHeader.pointCount) + " points in chunks of " +
                     std::to_string(mLayout.chunkSize) + " need " + std::to_string(need));
            }
        }
        // An entry takes at most 10 coded bytes; read no more than that from the file.
        const std::uint64_t most = std::min<std::uint64_t>(size - tableAt - 8, 10ull * count + 16);
        std::vector<unsigned char> data(static_cast<std::size_t>(most));
        mFile.readExact(data.data(), data.size(), "the LAZ chunk table");
        if (!laz::decodeChunkTable(data.data(), data.size(), count, mLayout.chunkSize, first,
                                   mChunks)) {
            fail(where + ": its entries end before its " + std::to_string(count) + " chunks do");
        }
        if (!variable) {
            mChunks.back().points = static_cast<std::uint32_t>(
                mHeader.pointCount - std::uint64_t(count - 1) * mLayout.chunkSize);
        }
        std::uint64_t points = 0;
        for (std::size_t i = 0; i < mChunks.size(); ++i) {
            const laz::Chunk& c = mChunks[i];
            if (c.offset + c.bytes > tableAt) {
                fail(where + ": chunk " + std::to_string(i) + " (" + std::to_string(c.bytes) +
                     " bytes at byte offset " + std::to_string(c.offset) +
                     ") runs past the table's own offset (a corrupt chunk table)");
            }
            points += c.points;
        }
        if (points != mHeader.pointCount) {
            fail(where + ": its chunks hold " + std::to_string(points) +
                 " points but the header declares " + std::to_string(mHeader.pointCount));
        }
    }

    // Chunks [first, first + count): their compressed bytes, then their records.
    struct Group {
        std::size_t first = 0, count = 0, points = 0;
        std::vector<std::vector<unsigned char>> bytes;
        std::vector<unsigned char> records;
        std::vector<std::string> errors;  ///< per chunk; empty when it decoded
    };

    // Reads chunk @p i's compressed bytes into @p bytes.
    void load(std::size_t i, std::vector<unsigned char>& bytes) {
        bytes.resize(static_cast<std::size_t>(mChunks[i].bytes));
        mFile.seek(mChunks[i].offset);
        mFile.readExact(bytes.data(), bytes.size(), "LAZ chunk " + std::to_string(i));
    }

    // Consecutive small chunks from mNext, four per thread so that chunks of unequal sizes
    // still balance, within kGroupPoints, their bytes read into @p g.
    bool prepare(Group& g) {
        while (mNext < mChunks.size() && mChunks[mNext].points == 0) ++mNext;
        const std::size_t threads =
            static_cast<std::size_t>(std::max(1, tbb::this_task_arena::max_concurrency()));
        std::size_t end = mNext;
        std::uint64_t points = 0;
        while (end < mChunks.size() && end - mNext < 4 * threads &&
               mChunks[end].points <= mStepPoints && points + mChunks[end].points <= kGroupPoints) {
            points += mChunks[end++].points;
        }
        g.first = mNext;
        g.count = end - mNext;
        g.points = static_cast<std::size_t>(points);
        if (g.count == 0) return false;
        if (g.bytes.size() < g.count) g.bytes.resize(g.count);
        for (std::size_t i = 0; i < g.count; ++i) load(g.first + i, g.bytes[i]);
        mNext = end;
        return true;
    }

    // Decodes a prepared group; touches nothing but @p g (and reads the layout and table).
    void decode(Group& g) const {
        const std::size_t record = mHeader.recordLength;
        std::vector<std::size_t> start(g.count + 1, 0);
        for (std::size_t i = 0; i < g.count; ++i)
            start[i + 1] = start[i] + mChunks[g.first + i].points;
        g.records.resize(g.points * record);
        g.errors.assign(g.count, {});
        tbb::parallel_for(
            tbb::blocked_range<std::size_t>(0, g.count, 1),
            [&](const tbb::blocked_range<std::size_t>& range) {
                for (std::size_t i = range.begin(); i != range.end(); ++i) {
                    const laz::Chunk& c = mChunks[g.first + i];
                    g.errors[i] = laz::decodeChunk(mLayout, g.bytes[i].data(), g.bytes[i].size(),
                                                   c.points, g.records.data() + start[i] * record);
                }
            },
            tbb::simple_partitioner());
    }

    bool refill() {
        const std::size_t record = mHeader.recordLength;
        mPos = mCount = 0;
        if (mBig) {  // the next step of a large chunk
            const std::uint32_t n = std::min(mBigLeft, mStepPoints);
            mBigRecords.resize(std::size_t(n) * record);
            const std::string error = mBig->decode(n, mBigRecords.data());
            if (!error.empty()) failChunk(mBigIndex, error);
            mBigLeft -= n;
            if (mBigLeft == 0) mBig.reset();
            mRecords = &mBigRecords;
            mCount = n;
            return true;
        }
        Group* group = &mGroups[mCurrent];
        if (mPending) {  // the group decoded in the background
            mTasks.wait();
            mPending = false;
            mCurrent ^= 1;
            group = &mGroups[mCurrent];
        } else {
            while (mNext < mChunks.size() && mChunks[mNext].points == 0) ++mNext;
            if (mNext == mChunks.size()) return false;
            if (mChunks[mNext].points > mStepPoints) {
                mBigIndex = mNext++;
                load(mBigIndex, mBigBytes);
                std::string error;
                mBig = laz::openChunk(mLayout, mBigBytes.data(), mBigBytes.size(),
                                      mChunks[mBigIndex].points, error);
                if (!mBig) failChunk(mBigIndex, error);
                mBigLeft = mChunks[mBigIndex].points;
                return refill();
            }
            prepare(*group);
            decode(*group);
        }
        for (std::size_t i = 0; i < group->count; ++i) {
            if (!group->errors[i].empty()) failChunk(group->first + i, group->errors[i]);
        }
        Group& next = mGroups[mCurrent ^ 1];
        if (prepare(next)) {
            mPending = true;
            mTasks.run([this, &next] { decode(next); });
        }
        mRecords = &group->records;
        mCount = group->points;
        return true;
    }

    InputFile& mFile;
    LasHeader mHeader;
    laz::Layout mLayout;
    const std::uint32_t mStepPoints;  ///< a chunk above it is decoded alone, this many at a time
    std::vector<laz::Chunk> mChunks;  ///< those to read, in file order
    std::size_t mTotalChunks = 0;     ///< in the chunk table
    std::size_t mNext = 0;            ///< the first chunk not yet in a group
    Group mGroups[2];                 ///< the one being consumed, and the next one
    int mCurrent = 0;
    bool mPending = false;  ///< the next group is decoding in mTasks
    tbb::task_group mTasks;
    const std::vector<unsigned char>* mRecords = nullptr;  ///< the records being consumed
    std::size_t mCount = 0, mPos = 0;
    std::unique_ptr<laz::ChunkDecoder> mBig;
    std::vector<unsigned char> mBigBytes, mBigRecords;
    std::size_t mBigIndex = 0;
    std::uint32_t mBigLeft = 0;
};

class LasPointReader final : public PointReader {
public:
    LasPointReader(PointFileInfo info, const ReadOptions& options, std::unique_ptr<InputFile> file,
                   const LasHeader& header, std::optional<laz::Layout> layout,
                   const std::optional<CopcInfo>& copc)
        : PointReader(std::move(info), options), mFile(std::move(file)), mHeader(header) {
        if (layout) {
            mLaz = std::make_unique<LazPoints>(*mFile, mHeader, std::move(*layout));
            mInfo.facts.emplace_back("LAZ chunks", std::to_string(mLaz->chunkCount()));
            if (copc && mOptions.box) {
                mLaz->selectCopcNodes(*copc, *mOptions.box);
                mInfo.facts.emplace_back("COPC nodes read (meeting the box)",
                                         std::to_string(mLaz->chunkCount()) + " of " +
                                             std::to_string(mLaz->totalChunks()));
            }
        } else {
            mFile->seek(mHeader.pointOffset);
        }
    }

    std::size_t readBatch(PointBatch& batch, std::size_t maxPoints) override {
        batch.clear();
        const std::uint64_t left = mHeader.pointCount - mDone;
        std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(left, maxPoints));
        if (n == 0) return 0;
        const std::size_t len = mHeader.recordLength;
        const unsigned char* records = nullptr;
        if (mLaz) {
            n = mLaz->next(n, records);
            if (n == 0) return 0;
        } else {
            mChunk.resize(n * len);
            mFile->readExact(mChunk.data(), mChunk.size(), "LAS point records");
            records = mChunk.data();
        }
        const int format = mHeader.pointFormat;
        const bool extended = format >= 6;
        const std::size_t rgb = kRgbOffset[format];
        batch.positions.resize(n);
        batch.intensities.resize(n);
        batch.classifications.resize(n);
        if (rgb) batch.colors.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            const unsigned char* r = records + i * len;
            for (int a = 0; a < 3; ++a) {
                batch.positions[i][a] =
                    loadLittle<std::int32_t>(r + 4 * a) * mHeader.scale[a] + mHeader.offset[a];
            }
            batch.intensities[i] = loadLittle<std::uint16_t>(r + 12);
            // Formats 0–5 pack the class into the low 5 bits (the top 3 are flags).
            batch.classifications[i] = extended ? r[16] : static_cast<std::uint8_t>(r[15] & 0x1f);
            if (rgb) {
                for (int c = 0; c < 3; ++c) {
                    // LAS colours are 16-bit; keep the high byte.
                    batch.colors[i][c] =
                        static_cast<std::uint8_t>(loadLittle<std::uint16_t>(r + rgb + 2 * c) >> 8);
                }
            }
        }
        mDone += n;
        return n;
    }

private:
    std::unique_ptr<InputFile> mFile;
    LasHeader mHeader;
    std::uint64_t mDone = 0;
    std::vector<unsigned char> mChunk;
    std::unique_ptr<LazPoints> mLaz;
};

}  // namespace

namespace {

// The header's fields, checked against each other and against the file's @p size.
LasHeader parseLasHeader(const unsigned char* h, std::size_t got, std::uint64_t size,
                         const std::filesystem::path& path) {
    LasHeader hd;
    hd.versionMajor = h[24];
    hd.versionMinor = h[25];
    if (hd.versionMajor != 1 || hd.versionMinor > 4) {
        throw InputError(path, "unsupported LAS version " + std::to_string(hd.versionMajor) + "." +
                                   std::to_string(hd.versionMinor) + " (supported: 1.0 to 1.4)");
    }
    hd.headerSize = loadLittle<std::uint16_t>(h + 94);
    hd.pointOffset = loadLittle<std::uint32_t>(h + 96);
    hd.vlrCount = loadLittle<std::uint32_t>(h + 100);
    hd.compressed = (h[104] & 0xC0) != 0;
    hd.pointFormat = h[104] & 0x3F;
    hd.recordLength = loadLittle<std::uint16_t>(h + 105);
    hd.legacyCount = loadLittle<std::uint32_t>(h + 107);
    for (int a = 0; a < 3; ++a) {
        hd.scale[a] = loadLittle<double>(h + 131 + 8 * a);
        hd.offset[a] = loadLittle<double>(h + 155 + 8 * a);
        hd.max[a] = loadLittle<double>(h + 179 + 16 * a);
        hd.min[a] = loadLittle<double>(h + 187 + 16 * a);
    }
    const std::size_t minHeader = hd.versionMinor >= 4 ? kHeader14Bytes : kHeader12Bytes;
    if (hd.headerSize < minHeader) {
        throw InputError(path, "LAS " + std::to_string(hd.versionMajor) + "." +
                                   std::to_string(hd.versionMinor) + " header size " +
                                   std::to_string(hd.headerSize) + " is below " +
                                   std::to_string(minHeader));
    }
    if (got < minHeader) throw InputError(path, "truncated LAS 1.4 header");
    hd.pointCount = hd.legacyCount;
    if (hd.versionMinor >= 4) {
        const auto count64 = loadLittle<std::uint64_t>(h + 247);
        if (count64 != 0) hd.pointCount = count64;
    }
    if (hd.pointFormat > 10) {
        throw InputError(path, "unsupported LAS point data format " +
                                   std::to_string(hd.pointFormat) + " (supported: 0 to 10)");
    }
    if (hd.recordLength < kRecordBytes[hd.pointFormat]) {
        throw InputError(path, "LAS point record length " + std::to_string(hd.recordLength) +
                                   " is shorter than point format " +
                                   std::to_string(hd.pointFormat) + " needs (" +
                                   std::to_string(kRecordBytes[hd.pointFormat]) + ")");
    }
    if (hd.pointOffset < hd.headerSize) {
        throw InputError(path, "LAS offset to point data (" + std::to_string(hd.pointOffset) +
                                   ") lies inside the header");
    }
    for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(hd.scale[a]) || hd.scale[a] == 0.0 || !std::isfinite(hd.offset[a])) {
            throw InputError(path, "LAS scale or offset is zero or not finite");
        }
        // Every int32 coordinate times the scale plus the offset must be finite, so that no
        // point can overflow to infinity.
        if (!std::isfinite(std::abs(hd.scale[a]) * 0x1p31 + std::abs(hd.offset[a]))) {
            throw InputError(path, std::string("LAS ") + "XYZ"[a] + " scale " +
                                       formatDouble(hd.scale[a]) + " and offset " +
                                       formatDouble(hd.offset[a]) +
                                       " overflow double precision for 32-bit coordinates");
        }
    }
    // Compressed points have no fixed size: the chunk table is checked against the file.
    if (hd.compressed) return hd;
    // Compare by division first so that a hostile count cannot overflow the product.
    const std::uint64_t room = size > hd.pointOffset ? size - hd.pointOffset : 0;
    if (hd.pointCount > room / hd.recordLength) {
        // In floating point: the product of a hostile count would wrap in 64 bits.
        char need[32];
        std::snprintf(need, sizeof need, "%.0f",
                      double(hd.pointOffset) + double(hd.pointCount) * double(hd.recordLength));
        throw InputError(path, "truncated: header declares " + std::to_string(hd.pointCount) +
                                   " points ending at byte offset " + need + " but the file has " +
                                   std::to_string(size) + " bytes");
    }

    return hd;
}

// What the header tells of the file, for info and the readers' callers.
PointFileInfo lasInfo(const std::filesystem::path& path, const LasHeader& hd,
                      const unsigned char* h) {
    PointFileInfo info;
    info.path = path;
    info.format = PointFormat::Las;
    info.encoding = std::to_string(hd.versionMajor) + "." + std::to_string(hd.versionMinor) +
                    ", point format " + std::to_string(hd.pointFormat);
    info.declaredPoints = hd.pointCount;
    info.attributes.intensity = true;
    info.attributes.classification = true;
    info.attributes.colors = kRgbOffset[hd.pointFormat] != 0;
    info.properties = {"X", "Y", "Z", "intensity", "classification"};
    if (info.attributes.colors) {
        info.properties.insert(info.properties.end(), {"red", "green", "blue"});
    }
    if (hd.min[0] <= hd.max[0] && std::isfinite(hd.min[0])) {
        info.originHint = hd.min;
        BBoxd box;
        box.expand(hd.min);
        box.expand(hd.max);
        info.declaredBounds = box;
    }
    auto text = [&](std::size_t at, std::size_t n) {
        std::string s(reinterpret_cast<const char*>(h + at), n);
        s.erase(s.find_last_not_of(std::string("\0 ", 2)) + 1);
        return s;
    };
    info.facts = {
        {"version", std::to_string(hd.versionMajor) + "." + std::to_string(hd.versionMinor)},
        {"point format", std::to_string(hd.pointFormat)},
        {"record length", std::to_string(hd.recordLength)},
        {"extra bytes per point", std::to_string(hd.recordLength - kRecordBytes[hd.pointFormat])},
        {"point count", std::to_string(hd.pointCount)},
        {"legacy point count", std::to_string(hd.legacyCount)},
        {"scale", formatVec(hd.scale)},
        {"offset", formatVec(hd.offset)},
        {"header min", formatVec(hd.min)},
        {"header max", formatVec(hd.max)},
        {"system identifier", text(26, 32)},
        {"generating software", text(58, 32)},
        {"creation day/year", std::to_string(loadLittle<std::uint16_t>(h + 90)) + "/" +
                                  std::to_string(loadLittle<std::uint16_t>(h + 92))},
        {"VLRs", std::to_string(hd.vlrCount)},
        {"global encoding", std::to_string(loadLittle<std::uint16_t>(h + 6))},
    };
    return info;
}

}  // namespace

namespace {

struct OpenedLas {
    LasHeader header;
    PointFileInfo info;
    std::optional<laz::Layout> layout;  ///< LAZ only
    std::optional<CopcInfo> copc;       ///< COPC only
};

// Parses the header and, for LAZ, the VLR that describes the compression.
OpenedLas openLas(InputFile* file) {
    const std::filesystem::path path = file->path();
    unsigned char h[kHeader14Bytes] = {};
    const std::size_t got = file->read(h, sizeof(h));
    if (got < 4 || std::string_view(reinterpret_cast<char*>(h), 4) != "LASF") {
        throw InputError(path, "not a LAS file (bad signature, expected 'LASF')");
    }
    if (got < kHeader12Bytes) {
        throw InputError(path, "truncated LAS header: " + std::to_string(got) + " bytes, need " +
                                   std::to_string(kHeader12Bytes));
    }
    const LasHeader hd = parseLasHeader(h, got, file->size(), path);
    PointFileInfo info = lasInfo(path, hd, h);
    std::optional<laz::Layout> layout;
    std::optional<CopcInfo> copcInfo;
    if (hd.compressed) {
        // The VLRs lie between the header and the point data; LASzip describes its items in
        // one of them. COPC puts its own VLR first.
        std::uint64_t at = hd.headerSize;
        bool copc = false;
        for (std::uint32_t i = 0; i < hd.vlrCount && !layout; ++i) {
            unsigned char v[kVlrHeaderBytes];
            if (at + kVlrHeaderBytes > hd.pointOffset) {
                throw InputError(path, "LAS VLR " + std::to_string(i) + " at byte offset " +
                                           std::to_string(at) + " runs into the point data");
            }
            file->seek(at);
            file->readExact(v, sizeof v, "a LAS VLR header");
            const std::string_view user(reinterpret_cast<const char*>(v + 2), 16);
            const auto record = loadLittle<std::uint16_t>(v + 18);
            const auto length = loadLittle<std::uint16_t>(v + 20);
            at += kVlrHeaderBytes;
            if (at + length > hd.pointOffset) {
                throw InputError(path, "LAS VLR " + std::to_string(i) + " at byte offset " +
                                           std::to_string(at - kVlrHeaderBytes) +
                                           " runs into the point data");
            }
            if (i == 0 && user.starts_with(std::string_view("copc\0", 5))) {
                copc = true;
                if (record == 1 && length >= kCopcInfoBytes) {
                    unsigned char c[kCopcInfoBytes];
                    file->readExact(c, sizeof c, "the COPC info VLR");
                    CopcInfo ci;
                    for (int a = 0; a < 3; ++a) ci.center[a] = loadLittle<double>(c + 8 * a);
                    ci.halfSize = loadLittle<double>(c + 24);
                    ci.rootOffset = loadLittle<std::uint64_t>(c + 40);
                    ci.rootBytes = loadLittle<std::uint64_t>(c + 48);
                    if (std::isfinite(ci.halfSize) && ci.halfSize > 0 &&
                        std::isfinite(ci.center[0] + ci.center[1] + ci.center[2])) {
                        copcInfo = ci;
                    }
                }
            }
            if (user.starts_with("laszip encoded") && record == kLaszipRecordId) {
                std::vector<unsigned char> payload(length);
                file->readExact(payload.data(), payload.size(), "the 'laszip encoded' VLR");
                layout = laz::parseLayout(payload.data(), payload.size(), hd.pointFormat,
                                          hd.recordLength, path);
            }
            at += length;
        }
        if (!layout) {
            throw InputError(path,
                             "LAZ: compressed point data but no 'laszip encoded' VLR "
                             "describing it");
        }
        info.encoding += copc ? ", COPC (LASzip " : ", LAZ (LASzip ";
        info.encoding += layout->version + ")";
        info.facts.emplace_back("compression",
                                std::string(layout->compressor == 3 ? "layered" : "point-wise") +
                                    " chunked, " +
                                    (layout->chunkSize == laz::kVariableChunks
                                         ? std::string("variable chunks")
                                         : "chunks of " + std::to_string(layout->chunkSize)));
    }
    return {hd, std::move(info), std::move(layout), copcInfo};
}

}  // namespace

std::unique_ptr<PointReader> openLasPoints(std::unique_ptr<InputFile> file,
                                           const ReadOptions& options) {
    OpenedLas las = openLas(file.get());
    return std::make_unique<LasPointReader>(std::move(las.info), options, std::move(file),
                                            las.header, std::move(las.layout), las.copc);
}

std::vector<unsigned char> readLasRecords(const std::filesystem::path& path,
                                          std::uint32_t stepPoints) {
    InputFile file(path);
    OpenedLas las = openLas(&file);
    const std::size_t len = las.header.recordLength;
    std::vector<unsigned char> records;
    if (!las.layout) {
        records.resize(static_cast<std::size_t>(las.header.pointCount) * len);
        file.seek(las.header.pointOffset);
        file.readExact(records.data(), records.size(), "LAS point records");
        return records;
    }
    LazPoints points(file, las.header, std::move(*las.layout), std::max(stepPoints, 1u));
    records.reserve(static_cast<std::size_t>(las.header.pointCount) * len);  // counts checked
    const unsigned char* next = nullptr;
    while (const std::size_t n = points.next(std::size_t(1) << 20, next)) {
        records.insert(records.end(), next, next + n * len);
    }
    return records;
}

}  // namespace vdbrecon::detail
