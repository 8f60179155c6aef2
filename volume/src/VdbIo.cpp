#include "vdbrecon/volume/VdbIo.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <string>

#include <openvdb/io/File.h>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

void initializeOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

namespace {

// Walks a .vdb file's header and grid descriptors (OpenVDB's layout: io::Archive::readHeader,
// MetaMap::readMeta, io::GridDescriptor::read) and checks every length and offset against the
// file's size, before OpenVDB reads the file whole. OpenVDB trusts the lengths it reads: a
// truncated or damaged file could make it allocate gigabytes, or take minutes, before it
// fails. Files older than version 212 (no grid offsets) are left to OpenVDB.
void checkVdbStructure(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open for reading");
    const std::uint64_t size = std::filesystem::file_size(path);
    auto fail = [&](const std::string& what) {
        throw InputError(path, "not a complete VDB file: " + what + " (the file has " +
                                   std::to_string(size) + " bytes)");
    };
    auto at = [&] { return static_cast<std::uint64_t>(in.tellg()); };
    auto read = [&](void* dst, std::uint64_t bytes, const char* what) {
        if (bytes > size - std::min(size, at())) fail(std::string(what) + " runs past the end");
        in.read(static_cast<char*>(dst), static_cast<std::streamsize>(bytes));
        if (!in) fail(std::string(what) + " runs past the end");
    };
    auto skip = [&](std::uint64_t bytes, const char* what) {
        if (bytes > size - std::min(size, at())) fail(std::string(what) + " runs past the end");
        in.seekg(static_cast<std::streamoff>(bytes), std::ios::cur);
    };
    auto skipString = [&](const char* what) {
        std::uint32_t length = 0;
        read(&length, 4, what);
        skip(length, what);
    };
    std::int64_t magic = 0;
    read(&magic, 8, "the header");
    if (magic != openvdb::OPENVDB_MAGIC) fail("no VDB magic number at its start");
    std::uint32_t version = 0;
    read(&version, 4, "the header");
    if (version < 212) return;
    skip(8, "the header");  // library version, major and minor
    char hasOffsets = 0;
    read(&hasOffsets, 1, "the header");
    if (version >= 220) skip(36, "the header");  // UUID
    std::int32_t entries = 0;
    read(&entries, 4, "the file's metadata");
    if (entries < 0) fail("a negative metadata count");
    for (std::int32_t i = 0; i < entries; ++i) {
        skipString("a metadata name");
        skipString("a metadata type");
        skipString("a metadata value");
    }
    if (!hasOffsets) return;
    std::int32_t grids = 0;
    read(&grids, 4, "the grid count");
    if (grids < 0) fail("a negative grid count");
    for (std::int32_t g = 0; g < grids; ++g) {
        const std::string which = "grid " + std::to_string(g + 1) + " of " + std::to_string(grids);
        skipString((which + "'s name").c_str());
        skipString((which + "'s type").c_str());
        if (version >= 216) skipString((which + "'s parent").c_str());
        std::int64_t offsets[3] = {0, 0, 0};  // grid, blocks, end
        read(offsets, sizeof offsets, (which + "'s descriptor").c_str());
        const std::int64_t here = static_cast<std::int64_t>(at());
        if (offsets[0] < here || offsets[1] < offsets[0] || offsets[2] < offsets[1] ||
            static_cast<std::uint64_t>(offsets[2]) > size) {
            fail(which + " claims bytes " + std::to_string(offsets[0]) + " to " +
                 std::to_string(offsets[2]));
        }
        in.seekg(offsets[2]);
    }
}

}  // namespace

openvdb::GridPtrVec readVdbFile(const std::filesystem::path& path) {
    initializeOpenVdb();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        throw IoError(path, "cannot open: no such file");
    }
    checkVdbStructure(path);
    try {
        openvdb::io::File file(path.string());
        file.open(false);  // read everything now: the file may be replaced after we return
        openvdb::GridPtrVecPtr grids = file.getGrids();
        file.close();
        return grids ? *grids : openvdb::GridPtrVec{};
    } catch (const openvdb::IoError& e) {
        throw InputError(path, std::string("not a readable VDB file: ") + e.what());
    } catch (const openvdb::Exception& e) {
        throw InputError(path, std::string("invalid VDB file: ") + e.what());
    }
}

void writeVdbFile(const openvdb::GridCPtrVec& grids, const std::filesystem::path& path,
                  const VdbWriteOptions& options) {
    initializeOpenVdb();
    openvdb::GridCPtrVec out;
    for (const auto& g : grids) {
        if (!options.half) {
            out.push_back(g);
            continue;
        }
        // A shallow copy (the tree is shared) that is saved as half floats; copyGrid() reads
        // the grid only, but OpenVDB declares it non-const.
        openvdb::GridBase::Ptr copy = std::const_pointer_cast<openvdb::GridBase>(g)->copyGrid();
        copy->setSaveFloatAsHalf(true);
        out.push_back(copy);
    }
    std::uint32_t compression = openvdb::io::COMPRESS_ACTIVE_MASK;
    if (options.compression == VdbCompression::Blosc) {
        compression |= openvdb::io::Archive::hasBloscCompression() ? openvdb::io::COMPRESS_BLOSC
                                                                   : openvdb::io::COMPRESS_ZIP;
    } else if (options.compression == VdbCompression::Zip) {
        compression |= openvdb::io::COMPRESS_ZIP;
    } else {
        compression = openvdb::io::COMPRESS_NONE;
    }
    AtomicFile file(path, AtomicFile::Mode::ByName);
    try {
        openvdb::io::File vdb(file.tempPath().string());
        vdb.setCompression(compression);
        vdb.write(out);
        vdb.close();
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("cannot write VDB file: ") + e.what());
    }
    file.commit();
}

std::vector<VdbGridInfo> describeVdbFile(const std::filesystem::path& path) {
    std::vector<VdbGridInfo> out;
    for (const auto& g : readVdbFile(path)) {
        VdbGridInfo info;
        info.name = g->getName();
        info.gridClass = openvdb::GridBase::gridClassToString(g->getGridClass());
        info.valueType = g->valueType();
        info.voxelSize = g->voxelSize();
        info.activeVoxels = g->activeVoxelCount();
        info.memoryBytes = g->memUsage();
        info.leafNodes = g->baseTree().leafCount();
        const openvdb::CoordBBox box = g->evalActiveVoxelBoundingBox();
        if (!box.empty()) {
            info.worldBounds = g->transform().indexToWorld(
                openvdb::BBoxd(box.min().asVec3d() - openvdb::Vec3d(0.5),
                               box.max().asVec3d() + openvdb::Vec3d(0.5)));
        }
        for (auto it = g->beginMeta(); it != g->endMeta(); ++it) {
            if (it->first.rfind("file_", 0) == 0) continue;  // OpenVDB's own bookkeeping
            // Doubles in full: offsets of georeferenced grids are about 1e6.
            std::string text = it->second->str();
            char buf[96];
            if (const auto* d = dynamic_cast<const openvdb::DoubleMetadata*>(it->second.get())) {
                std::snprintf(buf, sizeof buf, "%.17g", d->value());
                text = buf;
            } else if (const auto* v =
                           dynamic_cast<const openvdb::Vec3DMetadata*>(it->second.get())) {
                std::snprintf(buf, sizeof buf, "[%.17g, %.17g, %.17g]", v->value()[0],
                              v->value()[1], v->value()[2]);
                text = buf;
            }
            info.metadata.emplace_back(it->first, text);
        }
        out.push_back(std::move(info));
    }
    return out;
}

}  // namespace vdbrecon
