#pragma once
/// @file AtomicFile.h
/// @brief Output that appears all at once or not at all: data goes to a temporary file in the
/// target's folder, which is renamed over the target only by commit(). A writer that fails or
/// throws therefore never leaves a partial file behind.

#include <filesystem>
#include <fstream>
#include <memory>

namespace vdbrecon {

/// @brief Refuses to write @p output over @p input: an output that names the input file (the
/// same path, or another path to the same file) would replace what it is made from.
/// @throw InputError naming @p output.
void refuseOverwritingInput(const std::filesystem::path& input,
                            const std::filesystem::path& output);

/// @brief Makes SIGINT, SIGTERM and SIGHUP remove every AtomicFile's temporary file before
/// the process ends by the signal as it would have (so shells see 130, 143, 129). For
/// programs, not libraries: it installs process-wide handlers, and leaves a signal that was
/// ignored when it was called ignored. Up to 64 temporary files at a time are tracked.
void removeTemporaryFilesOnSignals();

class AtomicFile {
public:
    /// How the content gets into the temporary file.
    enum class Mode {
        Stream,  ///< through stream()
        ByName,  ///< by a library that opens tempPath() itself; stream() is not opened
    };

    /// @brief Creates a uniquely named temporary file beside @p target (and, in Stream mode,
    /// opens it for writing).
    /// @throw IoError if the folder does not exist or is not writable.
    explicit AtomicFile(std::filesystem::path target, Mode mode = Mode::Stream);

    /// @brief Removes the temporary file unless commit() succeeded.
    ~AtomicFile();

    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    /// @brief Binary stream onto the temporary file (1 MiB buffer).
    std::ostream& stream() { return mStream; }

    /// @brief Path of the temporary file, for libraries that write by name (Mode::ByName).
    const std::filesystem::path& tempPath() const { return mTemp; }
    const std::filesystem::path& target() const { return mTarget; }

    /// @brief Flushes, closes and renames the temporary file onto the target.
    /// @throw IoError when any write failed (disk full, for example) or the rename fails.
    void commit();

private:
    std::filesystem::path mTarget;
    std::filesystem::path mTemp;
    std::ofstream mStream;
    std::unique_ptr<char[]> mBuffer;
    bool mCommitted = false;
    int mSlot = -1;  ///< where the signal handler finds mTemp (-1: not tracked)
};

}  // namespace vdbrecon
