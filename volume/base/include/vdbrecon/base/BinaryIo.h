#pragma once
/// @file BinaryIo.h
/// @brief Fixed-endian loads and stores of arithmetic values, for the binary file formats
/// (PLY, LAS, PCD, STL), correct on hosts of either byte order; and native-order arrays, for
/// work files that the machines of one run write and read (tiles).

#include <bit>
#include <cstddef>
#include <cstring>
#include <istream>
#include <ostream>
#include <type_traits>

namespace vdbrecon {

/// @brief Reads a @p T stored at @p bytes in the given byte order (@p bytes may be unaligned).
template <typename T>
T loadEndian(const unsigned char* bytes, bool bigEndian) {
    static_assert(std::is_arithmetic_v<T>);
    unsigned char tmp[sizeof(T)];
    std::memcpy(tmp, bytes, sizeof(T));
    if (bigEndian != (std::endian::native == std::endian::big)) {
        for (std::size_t i = 0; i < sizeof(T) / 2; ++i) {
            const unsigned char c = tmp[i];
            tmp[i] = tmp[sizeof(T) - 1 - i];
            tmp[sizeof(T) - 1 - i] = c;
        }
    }
    T value;
    std::memcpy(&value, tmp, sizeof(T));
    return value;
}

template <typename T>
T loadLittle(const unsigned char* bytes) {
    return loadEndian<T>(bytes, false);
}

/// @brief Stores @p value at @p bytes in the given byte order.
template <typename T>
void storeEndian(unsigned char* bytes, T value, bool bigEndian) {
    static_assert(std::is_arithmetic_v<T>);
    std::memcpy(bytes, &value, sizeof(T));
    if (bigEndian != (std::endian::native == std::endian::big)) {
        for (std::size_t i = 0; i < sizeof(T) / 2; ++i) {
            const unsigned char c = bytes[i];
            bytes[i] = bytes[sizeof(T) - 1 - i];
            bytes[sizeof(T) - 1 - i] = c;
        }
    }
}

/// @brief Writes @p value to @p out in little-endian order.
template <typename T>
void writeLittle(std::ostream& out, T value) {
    unsigned char bytes[sizeof(T)];
    storeEndian(bytes, value, false);
    out.write(reinterpret_cast<const char*>(bytes), sizeof(T));
}

/// @brief Little-endian values gathered into a buffer that goes to a stream 256 KiB at a time:
/// writers of large binary files make one stream call per block instead of one per value.
/// flush() before using the stream otherwise (the destructor does not write).
class LittleWriter {
public:
    explicit LittleWriter(std::ostream& out) : mOut(out) {}
    LittleWriter(const LittleWriter&) = delete;
    LittleWriter& operator=(const LittleWriter&) = delete;

    template <typename T>
    void put(T value) {
        if (mUsed + sizeof(T) > kBytes) flush();
        storeEndian(mBuffer + mUsed, value, false);
        mUsed += sizeof(T);
    }

    void flush() {
        mOut.write(reinterpret_cast<const char*>(mBuffer), static_cast<std::streamsize>(mUsed));
        mUsed = 0;
    }

private:
    static constexpr std::size_t kBytes = 1 << 18;
    std::ostream& mOut;
    std::size_t mUsed = 0;
    unsigned char mBuffer[kBytes];
};

/// @brief Writes @p n values of trivially copyable @p T in native byte order.
template <typename T>
void writeNative(std::ostream& out, const T* data, std::size_t n) {
    static_assert(std::is_trivially_copyable_v<T>);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
}

/// @brief Reads @p n values written by writeNative(); false when the stream ends first.
template <typename T>
bool readNative(std::istream& in, T* data, std::size_t n) {
    static_assert(std::is_trivially_copyable_v<T>);
    in.read(reinterpret_cast<char*>(data), static_cast<std::streamsize>(n * sizeof(T)));
    return static_cast<bool>(in);
}

}  // namespace vdbrecon
