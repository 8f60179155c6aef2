#pragma once
/// @file InputFile.h
/// @brief Sequential, buffered reading of a file of any size: binary records and text lines
/// come from a fixed 1 MiB window, never from the whole file in one buffer. Every reader of
/// the project uses it, so all of them report errors with the file name, the byte offset and,
/// for text, the line number. The same interface reads bytes already in memory, so that every
/// reader can also parse a buffer (the fuzz targets feed them thousands of inputs a second).

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <string_view>

namespace vdbrecon {

class InputFile {
public:
    /// @brief Opens @p path for reading.
    /// @throw IoError if it does not exist, is a folder, or cannot be opened.
    explicit InputFile(std::filesystem::path path);
    /// @brief Reads @p bytes, which must outlive this object, as if they were a file named
    /// @p name (messages name it; readers that look at the extension see it).
    InputFile(std::filesystem::path name, std::span<const char> bytes);
    ~InputFile();

    InputFile(const InputFile&) = delete;
    InputFile& operator=(const InputFile&) = delete;

    const std::filesystem::path& path() const { return mPath; }
    /// @brief Size of the file in bytes when opened.
    std::uint64_t size() const { return mSize; }
    /// @brief Offset of the next byte to be consumed.
    std::uint64_t offset() const { return mBufferStart + mPos; }
    /// @brief Number of the line readLine() returned last (1-based; 0 before the first).
    std::uint64_t lineNumber() const { return mLine; }

    /// @brief Copies up to @p n bytes into @p dst.
    /// @return the number of bytes copied; less than @p n only at the end of the file.
    std::size_t read(void* dst, std::size_t n);

    /// @brief Copies exactly @p n bytes into @p dst.
    /// @throw InputError "truncated at byte offset X while reading WHAT" at the end of the file.
    void readExact(void* dst, std::size_t n, std::string_view what);

    /// @brief Reads the next line without its terminator ("\n" or "\r\n").
    /// @return false at the end of the file (no line was read).
    /// @throw InputError for a line longer than 1 MiB (not a text file).
    bool readLine(std::string& line);

    /// @brief Moves to an absolute byte offset (may be past the end: reads then return 0).
    void seek(std::uint64_t offset);

    /// @brief Error naming this file, the current byte offset and, for text, the line.
    [[nodiscard]] std::string where() const;

private:
    bool fill();

    std::filesystem::path mPath;
    std::FILE* mFile = nullptr;  ///< null when reading memory
    std::uint64_t mSize = 0;
    std::unique_ptr<char[]> mBuffer;  ///< the window of a file; unused for memory
    const char* mData = nullptr;      ///< the window: mBuffer, or the whole memory input
    std::size_t mPos = 0;             ///< next unread byte in mData
    std::size_t mLen = 0;             ///< valid bytes in mData
    std::uint64_t mBufferStart = 0;   ///< file offset of mData[0]
    std::uint64_t mLine = 0;
};

}  // namespace vdbrecon
