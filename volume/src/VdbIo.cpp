#include "vdbrecon/volume/VdbIo.h"

#include <cstdio>
#include <mutex>

#include <openvdb/io/File.h>

#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/base/Error.h"

namespace vdbrecon {

void initializeOpenVdb() {
    static std::once_flag once;
    std::call_once(once, [] { openvdb::initialize(); });
}

openvdb::GridPtrVec readVdbFile(const std::filesystem::path& path) {
    initializeOpenVdb();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        throw IoError(path, "cannot open: no such file");
    }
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
