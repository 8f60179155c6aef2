#include "vdbrecon/base/AtomicFile.h"

#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <system_error>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

void refuseOverwritingInput(const std::filesystem::path& input,
                            const std::filesystem::path& output) {
    if (input.empty() || output.empty()) return;
    std::error_code ec;
    if (std::filesystem::equivalent(input, output, ec) && !ec) {
        throw InputError(output,
                         "is the input file, which the output would replace; write "
                         "to another path");
    }
}

namespace {
constexpr std::size_t kBufferBytes = 1 << 20;
}

AtomicFile::AtomicFile(std::filesystem::path target, Mode mode) : mTarget(std::move(target)) {
    std::filesystem::path folder = mTarget.parent_path();
    if (folder.empty()) folder = ".";
    std::error_code ec;
    if (!std::filesystem::is_directory(folder, ec)) {
        throw IoError(mTarget, "cannot write: folder '" + folder.string() + "' does not exist");
    }
    // mkstemp gives a name nobody else holds; the stream then reopens it by name. The leading
    // dot keeps half-written files out of casual listings.
    std::string pattern = (folder / ("." + mTarget.filename().string() + ".tmp-XXXXXX")).string();
    int fd = ::mkstemp(pattern.data());
    if (fd < 0) {
        throw IoError(mTarget,
                      std::string("cannot create a temporary file: ") + std::strerror(errno));
    }
    ::close(fd);
    mTemp = pattern;
    if (mode == Mode::ByName) return;
    mBuffer = std::make_unique<char[]>(kBufferBytes);
    mStream.rdbuf()->pubsetbuf(mBuffer.get(), kBufferBytes);
    // "r+", not "w": the file is new and empty, and on ext4 a truncating open makes close()
    // write back the whole file before it returns (auto_da_alloc; 0.24 s for a 496 MB mesh).
    mStream.open(mTemp, std::ios::binary | std::ios::in | std::ios::out);
    if (!mStream) {
        std::filesystem::remove(mTemp, ec);
        throw IoError(mTarget, "cannot open a temporary file for writing");
    }
}

AtomicFile::~AtomicFile() {
    if (!mCommitted) {
        mStream.close();
        std::error_code ec;
        std::filesystem::remove(mTemp, ec);
    }
}

void AtomicFile::commit() {
    if (mStream.is_open()) {
        mStream.flush();
        const bool ok = static_cast<bool>(mStream);
        mStream.close();
        if (!ok || mStream.fail()) {
            throw IoError(mTarget, "write failed (disk full or device error)");
        }
    }
    // Files from mkstemp are private (0600); give the result the usual permissions.
    std::error_code ec;
    std::filesystem::permissions(
        mTemp,
        std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
            std::filesystem::perms::group_read | std::filesystem::perms::others_read,
        ec);
    std::filesystem::rename(mTemp, mTarget, ec);
    if (ec) throw IoError(mTarget, "cannot rename the finished file into place: " + ec.message());
    mCommitted = true;
}

}  // namespace vdbrecon
