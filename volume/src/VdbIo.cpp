#include "vdbrecon/volume/VdbIo.h"

#include <mutex>

#include <openvdb/io/File.h>

#include "vdbrecon/volume/AtomicFile.h"
#include "vdbrecon/volume/Error.h"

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

void writeVdbFile(const openvdb::GridCPtrVec& grids, const std::filesystem::path& path) {
    initializeOpenVdb();
    AtomicFile out(path, AtomicFile::Mode::ByName);
    try {
        openvdb::io::File file(out.tempPath().string());
        file.write(grids);
        file.close();
    } catch (const openvdb::Exception& e) {
        throw IoError(path, std::string("cannot write VDB file: ") + e.what());
    }
    out.commit();
}

}  // namespace vdbrecon
