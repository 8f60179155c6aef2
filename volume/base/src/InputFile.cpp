#include "vdbrecon/base/InputFile.h"

#include <cerrno>
#include <cstring>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {
// 1 MiB: large enough that per-call overhead vanishes next to parsing, small enough that
// memory does not depend on the file.
constexpr std::size_t kBufferBytes = 1 << 20;
constexpr std::size_t kMaxLineBytes = 1 << 20;
}  // namespace

InputFile::InputFile(std::filesystem::path path) : mPath(std::move(path)) {
    std::error_code ec;
    const auto status = std::filesystem::status(mPath, ec);
    if (ec || !std::filesystem::exists(status)) {
        throw IoError(mPath, "cannot open: no such file");
    }
    if (std::filesystem::is_directory(status)) throw IoError(mPath, "cannot open: is a folder");
    mFile = std::fopen(mPath.c_str(), "rb");
    if (!mFile) throw IoError(mPath, std::string("cannot open: ") + std::strerror(errno));
    mSize = std::filesystem::file_size(mPath, ec);
    if (ec) mSize = 0;
    // Not value-initialized: zeroing 1 MiB per open would cost more than parsing a small file.
    mBuffer = std::make_unique_for_overwrite<char[]>(kBufferBytes);
    mData = mBuffer.get();
}

InputFile::InputFile(std::filesystem::path name, std::span<const char> bytes)
    : mPath(std::move(name)), mSize(bytes.size()), mData(bytes.data()), mLen(bytes.size()) {}

InputFile::~InputFile() {
    if (mFile) std::fclose(mFile);
}

bool InputFile::fill() {
    if (!mFile) return false;  // memory: the one window is the whole input
    mBufferStart += mLen;
    mPos = 0;
    mLen = std::fread(mBuffer.get(), 1, kBufferBytes, mFile);
    if (mLen == 0 && std::ferror(mFile)) {
        throw IoError(mPath, "read failed at byte offset " + std::to_string(mBufferStart));
    }
    return mLen > 0;
}

std::size_t InputFile::read(void* dst, std::size_t n) {
    auto* out = static_cast<char*>(dst);
    std::size_t done = 0;
    while (done < n) {
        if (mPos == mLen && !fill()) break;
        const std::size_t take = std::min(n - done, mLen - mPos);
        std::memcpy(out + done, mData + mPos, take);
        mPos += take;
        done += take;
    }
    return done;
}

void InputFile::readExact(void* dst, std::size_t n, std::string_view what) {
    const std::uint64_t start = offset();
    if (read(dst, n) != n) {
        throw InputError(mPath, "truncated at byte offset " + std::to_string(start) +
                                    " while reading " + std::string(what));
    }
}

bool InputFile::readLine(std::string& line) {
    line.clear();
    bool any = false;
    for (;;) {
        if (mPos == mLen && !fill()) break;
        any = true;
        const char* begin = mData + mPos;
        const auto* nl = static_cast<const char*>(std::memchr(begin, '\n', mLen - mPos));
        const std::size_t take = nl ? static_cast<std::size_t>(nl - begin) : mLen - mPos;
        if (line.size() + take > kMaxLineBytes) {
            throw InputError(mPath, "line " + std::to_string(mLine + 1) +
                                        " is longer than 1 MiB: not a text file?");
        }
        line.append(begin, take);
        mPos += take;
        if (nl) {
            ++mPos;
            break;
        }
    }
    if (!any) return false;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    ++mLine;
    return true;
}

void InputFile::seek(std::uint64_t target) {
    if (!mFile) {
        mPos = static_cast<std::size_t>(std::min<std::uint64_t>(target, mLen));
        mBufferStart = target - mPos;  // past the end, offset() still says where we are
        return;
    }
    if (target >= mBufferStart && target <= mBufferStart + mLen) {
        mPos = static_cast<std::size_t>(target - mBufferStart);
        return;
    }
    if (std::fseek(mFile, static_cast<long>(target), SEEK_SET) != 0) {
        throw IoError(mPath, "cannot seek to byte offset " + std::to_string(target));
    }
    mBufferStart = target;
    mPos = mLen = 0;
}

std::string InputFile::where() const {
    std::string s = "byte offset " + std::to_string(offset());
    if (mLine > 0) s = "line " + std::to_string(mLine) + " (" + s + ")";
    return s;
}

}  // namespace vdbrecon
