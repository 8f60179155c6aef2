#include "vdbrecon/base/AtomicFile.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>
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

// The temporary files that exist now, for the signal handler: fixed slots, so that the
// handler reads them without locks or allocation. A slot is claimed, its path written, and
// only then marked live; the handler reads live slots only.
constexpr int kSlots = 64;
struct TempSlot {
    std::atomic<bool> claimed{false};
    std::atomic<bool> live{false};
    char path[4096];
};
TempSlot gTempSlots[kSlots];

int trackTemporary(const std::string& path) {
    if (path.size() >= sizeof(TempSlot::path)) return -1;
    for (int i = 0; i < kSlots; ++i) {
        bool expected = false;
        if (!gTempSlots[i].claimed.compare_exchange_strong(expected, true)) continue;
        std::memcpy(gTempSlots[i].path, path.c_str(), path.size() + 1);
        gTempSlots[i].live.store(true, std::memory_order_release);
        return i;
    }
    return -1;  // more at once than the slots: this one is not removed on a signal
}

void untrackTemporary(int slot) {
    if (slot < 0) return;
    gTempSlots[slot].live.store(false, std::memory_order_release);
    gTempSlots[slot].claimed.store(false, std::memory_order_release);
}

extern "C" void removeTemporariesAndDie(int sig) {
    for (TempSlot& slot : gTempSlots) {
        if (slot.live.load(std::memory_order_acquire)) ::unlink(slot.path);
    }
    // End as the signal would have, so that the parent sees it.
    ::signal(sig, SIG_DFL);
    ::raise(sig);
}
}  // namespace

void removeTemporaryFilesOnSignals() {
    for (const int sig : {SIGINT, SIGTERM, SIGHUP}) {
        struct sigaction old {};
        if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler == SIG_IGN) continue;
        struct sigaction action {};
        action.sa_handler = removeTemporariesAndDie;
        sigemptyset(&action.sa_mask);
        ::sigaction(sig, &action, nullptr);
    }
}

AtomicFile::AtomicFile(std::filesystem::path target, Mode mode) : mTarget(std::move(target)) {
    std::filesystem::path folder = mTarget.parent_path();
    if (folder.empty()) folder = ".";
    std::error_code ec;
    if (!std::filesystem::is_directory(folder, ec)) {
        throw IoError(mTarget, "cannot write: folder '" + folder.string() + "' does not exist");
    }
    // The name is tracked for the signal handler before the file exists: tracked after, a
    // signal between the two left the file behind. It is the process's own (its id and a
    // count), so that what the handler may unlink before the exclusive create below is never
    // another process's live file; a name that exists (a dead process's of the same id) is
    // passed over. The leading dot keeps half-written files out of casual listings.
    static std::atomic<std::uint64_t> count{0};
    const std::string stem = (folder / ("." + mTarget.filename().string() + ".tmp-")).string();
    for (int attempt = 0;; ++attempt) {
        const std::string name = stem + std::to_string(::getpid()) + "-" +
                                 std::to_string(count.fetch_add(1, std::memory_order_relaxed));
        mSlot = trackTemporary(name);
        const int fd = ::open(name.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
        if (fd >= 0) {
            ::close(fd);
            mTemp = name;
            break;
        }
        const int error = errno;
        untrackTemporary(mSlot);
        mSlot = -1;
        if (error != EEXIST || attempt == 1000) {
            throw IoError(mTarget,
                          std::string("cannot create a temporary file: ") + std::strerror(error));
        }
    }
    if (mode == Mode::ByName) return;
    mBuffer = std::make_unique<char[]>(kBufferBytes);
    mStream.rdbuf()->pubsetbuf(mBuffer.get(), kBufferBytes);
    // "r+", not "w": the file is new and empty, and on ext4 a truncating open makes close()
    // write back the whole file before it returns (auto_da_alloc; 0.24 s for a 496 MB mesh).
    mStream.open(mTemp, std::ios::binary | std::ios::in | std::ios::out);
    if (!mStream) {
        std::filesystem::remove(mTemp, ec);
        untrackTemporary(mSlot);
        throw IoError(mTarget, "cannot open a temporary file for writing");
    }
}

AtomicFile::~AtomicFile() {
    if (!mCommitted) {
        mStream.close();
        std::error_code ec;
        std::filesystem::remove(mTemp, ec);
    }
    untrackTemporary(mSlot);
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
    // The temporary file is private (0600); give the result the usual permissions.
    std::error_code ec;
    std::filesystem::permissions(
        mTemp,
        std::filesystem::perms::owner_read | std::filesystem::perms::owner_write |
            std::filesystem::perms::group_read | std::filesystem::perms::others_read,
        ec);
    std::filesystem::rename(mTemp, mTarget, ec);
    if (ec) throw IoError(mTarget, "cannot rename the finished file into place: " + ec.message());
    mCommitted = true;
    untrackTemporary(mSlot);
    mSlot = -1;
}

}  // namespace vdbrecon
