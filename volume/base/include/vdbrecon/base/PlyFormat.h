#pragma once
/// @file PlyFormat.h
/// @brief The PLY file format (Turk, 1994) as far as vdbrecon reads and writes it: the header
/// model and a record reader for all three encodings. Shared by the mesh reader and the point
/// cloud reader in the engine.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "vdbrecon/base/BinaryIo.h"
#include "vdbrecon/base/InputFile.h"

namespace vdbrecon {

enum class PlyEncoding { Ascii, BinaryLittleEndian, BinaryBigEndian };
enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

/// @brief Size in bytes of one value of @p type.
inline std::size_t plySize(PlyType type) {
    switch (type) {
        case PlyType::Int8:
        case PlyType::UInt8:
            return 1;
        case PlyType::Int16:
        case PlyType::UInt16:
            return 2;
        case PlyType::Int32:
        case PlyType::UInt32:
        case PlyType::Float32:
            return 4;
        case PlyType::Float64:
            return 8;
    }
    return 0;
}
/// @brief Canonical header name of @p type ("float", "uchar", ...).
const char* plyTypeName(PlyType type);
const char* plyEncodingName(PlyEncoding encoding);

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::Float32;  ///< value type; item type for a list
    bool isList = false;
    PlyType countType = PlyType::UInt8;  ///< for lists only
};

struct PlyElement {
    std::string name;
    std::uint64_t count = 0;
    std::vector<PlyProperty> properties;

    /// @brief Index of the property called @p name, if there is one.
    std::optional<std::size_t> find(std::string_view wanted) const;
    /// @brief Bytes per binary record, or 0 when a list property makes it variable.
    std::size_t fixedRecordBytes() const;
};

struct PlyHeader {
    PlyEncoding encoding = PlyEncoding::BinaryLittleEndian;
    std::vector<PlyElement> elements;
    std::vector<std::string> comments;
    std::uint64_t dataOffset = 0;  ///< byte offset of the first record

    std::optional<std::size_t> findElement(std::string_view name) const;
};

/// @brief Parses the header at the start of @p file and leaves the file at the first record.
/// @throw InputError for a missing magic, an unknown format, type or keyword, or a header
/// without end_header.
PlyHeader readPlyHeader(InputFile& file);

/// @brief Reads the records of one element in file order. Scalar properties come out as
/// double (exact for every PLY type); list properties as their items.
///
/// The reader must be positioned at the element's first record: construct it right after
/// readPlyHeader() for the first element, or after skipping the earlier elements with
/// skipElement().
class PlyRecordReader {
public:
    PlyRecordReader(InputFile& file, const PlyHeader& header, std::size_t element);

    /// @brief Reads the next record. values[p] receives scalar property p (lists give their
    /// item count there); lists[p] receives the items of list property p when @p lists is
    /// not null.
    /// @throw InputError on a truncated or malformed record (naming offset or line).
    void next(std::span<double> values, std::vector<std::vector<double>>* lists = nullptr);

    /// @brief Copies the bytes of the next @p count records to @p dst, which must have room
    /// for count × fixedRecordBytes(). Only for binary elements without list properties.
    /// @throw InputError when fewer records remain or the file ends first.
    void readRaw(unsigned char* dst, std::uint64_t count);

    /// @brief Skips all remaining records of the element.
    void skipRemaining();

    std::uint64_t remaining() const { return mRemaining; }

private:
    void nextAscii(std::span<double> values, std::vector<std::vector<double>>* lists);
    double readBinary(PlyType type);

    InputFile& mFile;
    const PlyElement& mElement;
    PlyEncoding mEncoding;
    std::uint64_t mRemaining;
    std::size_t mFixedBytes;
    std::vector<unsigned char> mRecord;
    std::string mLine;
    std::string mWhat;  ///< "PLY element 'NAME'", for errors; built once, not per record
};

/// @brief Decodes one binary value of @p type at @p bytes. Inline: readers call it for every
/// value of every record.
inline double decodePly(const unsigned char* bytes, PlyType type, bool bigEndian) {
    switch (type) {
        case PlyType::Int8:
            return static_cast<std::int8_t>(bytes[0]);
        case PlyType::UInt8:
            return bytes[0];
        case PlyType::Int16:
            return loadEndian<std::int16_t>(bytes, bigEndian);
        case PlyType::UInt16:
            return loadEndian<std::uint16_t>(bytes, bigEndian);
        case PlyType::Int32:
            return loadEndian<std::int32_t>(bytes, bigEndian);
        case PlyType::UInt32:
            return loadEndian<std::uint32_t>(bytes, bigEndian);
        case PlyType::Float32:
            return loadEndian<float>(bytes, bigEndian);
        case PlyType::Float64:
            return loadEndian<double>(bytes, bigEndian);
    }
    return 0.0;
}

}  // namespace vdbrecon
