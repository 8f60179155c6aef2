#include "vdbrecon/base/PlyFormat.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "vdbrecon/base/Error.h"

namespace vdbrecon {

namespace {

struct TypeName {
    const char* name;
    PlyType type;
};
// Both the original names and the sized aliases that many writers use.
constexpr TypeName kTypeNames[] = {
    {"char", PlyType::Int8},       {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
    {"uint8", PlyType::UInt8},     {"short", PlyType::Int16},     {"int16", PlyType::Int16},
    {"ushort", PlyType::UInt16},   {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
    {"int32", PlyType::Int32},     {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
    {"float", PlyType::Float32},   {"float32", PlyType::Float32}, {"double", PlyType::Float64},
    {"float64", PlyType::Float64},
};

std::optional<PlyType> parseType(std::string_view s) {
    for (const auto& t : kTypeNames) {
        if (s == t.name) return t.type;
    }
    return std::nullopt;
}

std::vector<std::string_view> splitWords(std::string_view line) {
    std::vector<std::string_view> words;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        const std::size_t start = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
        if (i > start) words.push_back(line.substr(start, i - start));
    }
    return words;
}

}  // namespace

const char* plyTypeName(PlyType type) {
    switch (type) {
        case PlyType::Int8:
            return "char";
        case PlyType::UInt8:
            return "uchar";
        case PlyType::Int16:
            return "short";
        case PlyType::UInt16:
            return "ushort";
        case PlyType::Int32:
            return "int";
        case PlyType::UInt32:
            return "uint";
        case PlyType::Float32:
            return "float";
        case PlyType::Float64:
            return "double";
    }
    return "?";
}

const char* plyEncodingName(PlyEncoding encoding) {
    switch (encoding) {
        case PlyEncoding::Ascii:
            return "ascii";
        case PlyEncoding::BinaryLittleEndian:
            return "binary_little_endian";
        case PlyEncoding::BinaryBigEndian:
            return "binary_big_endian";
    }
    return "?";
}

std::optional<std::size_t> PlyElement::find(std::string_view wanted) const {
    for (std::size_t i = 0; i < properties.size(); ++i) {
        if (properties[i].name == wanted) return i;
    }
    return std::nullopt;
}

std::size_t PlyElement::fixedRecordBytes() const {
    std::size_t bytes = 0;
    for (const auto& p : properties) {
        if (p.isList) return 0;
        bytes += plySize(p.type);
    }
    return bytes;
}

std::optional<std::size_t> PlyHeader::findElement(std::string_view name) const {
    for (std::size_t i = 0; i < elements.size(); ++i) {
        if (elements[i].name == name) return i;
    }
    return std::nullopt;
}

PlyHeader readPlyHeader(InputFile& file) {
    PlyHeader header;
    std::string line;
    if (!file.readLine(line) || line != "ply") {
        throw InputError(file.path(), "not a PLY file (first line is not 'ply')");
    }
    bool haveFormat = false;
    auto fail = [&](const std::string& problem) -> InputError {
        return InputError(file.path(),
                          "PLY header line " + std::to_string(file.lineNumber()) + ": " + problem);
    };
    for (;;) {
        if (!file.readLine(line)) throw fail("header ends without 'end_header'");
        const auto words = splitWords(line);
        if (words.empty()) continue;
        const std::string_view key = words[0];
        if (key == "end_header") break;
        if (key == "comment" || key == "obj_info") {
            const std::size_t at = line.find(key) + key.size();
            std::string text = at < line.size() ? line.substr(at + 1) : std::string();
            header.comments.push_back(std::move(text));
        } else if (key == "format") {
            if (words.size() != 3) throw fail("expected 'format ENCODING 1.0'");
            if (words[1] == "ascii") {
                header.encoding = PlyEncoding::Ascii;
            } else if (words[1] == "binary_little_endian") {
                header.encoding = PlyEncoding::BinaryLittleEndian;
            } else if (words[1] == "binary_big_endian") {
                header.encoding = PlyEncoding::BinaryBigEndian;
            } else {
                throw fail("unknown encoding '" + std::string(words[1]) + "'");
            }
            if (words[2] != "1.0")
                throw fail("unsupported version '" + std::string(words[2]) + "'");
            haveFormat = true;
        } else if (key == "element") {
            if (words.size() != 3) throw fail("expected 'element NAME COUNT'");
            PlyElement element;
            element.name = std::string(words[1]);
            const auto* end = words[2].data() + words[2].size();
            auto [ptr, ec] = std::from_chars(words[2].data(), end, element.count);
            if (ec != std::errc() || ptr != end) {
                throw fail("bad element count '" + std::string(words[2]) + "'");
            }
            header.elements.push_back(std::move(element));
        } else if (key == "property") {
            if (header.elements.empty()) throw fail("property before any element");
            PlyProperty property;
            if (words.size() == 5 && words[1] == "list") {
                auto count = parseType(words[2]);
                auto item = parseType(words[3]);
                if (!count || !item) throw fail("unknown list type in '" + line + "'");
                if (*count == PlyType::Float32 || *count == PlyType::Float64) {
                    throw fail("list count type must be an integer");
                }
                property.isList = true;
                property.countType = *count;
                property.type = *item;
                property.name = std::string(words[4]);
            } else if (words.size() == 3) {
                auto type = parseType(words[1]);
                if (!type) throw fail("unknown property type '" + std::string(words[1]) + "'");
                property.type = *type;
                property.name = std::string(words[2]);
            } else {
                throw fail("expected 'property TYPE NAME' or 'property list CT IT NAME'");
            }
            header.elements.back().properties.push_back(std::move(property));
        } else {
            throw fail("unknown keyword '" + std::string(key) + "'");
        }
    }
    if (!haveFormat) throw InputError(file.path(), "PLY header has no 'format' line");
    header.dataOffset = file.offset();
    return header;
}

PlyRecordReader::PlyRecordReader(InputFile& file, const PlyHeader& header, std::size_t element)
    : mFile(file),
      mElement(header.elements.at(element)),
      mEncoding(header.encoding),
      mRemaining(mElement.count),
      mFixedBytes(mElement.fixedRecordBytes()),
      mWhat("PLY element '" + mElement.name + "'") {
    mRecord.resize(mFixedBytes);
}

double PlyRecordReader::readBinary(PlyType type) {
    unsigned char bytes[8];
    mFile.readExact(bytes, plySize(type), mWhat);
    return decodePly(bytes, type, mEncoding == PlyEncoding::BinaryBigEndian);
}

void PlyRecordReader::next(std::span<double> values, std::vector<std::vector<double>>* lists) {
    if (mRemaining == 0) throw InputError(mFile.path(), "read past the last PLY record");
    --mRemaining;
    if (mEncoding == PlyEncoding::Ascii) {
        nextAscii(values, lists);
        return;
    }
    const bool big = mEncoding == PlyEncoding::BinaryBigEndian;
    const auto& props = mElement.properties;
    if (mFixedBytes > 0) {
        // Fast path for list-free records: one copy out of the file window, then decode.
        mFile.readExact(mRecord.data(), mFixedBytes, mWhat);
        std::size_t at = 0;
        for (std::size_t p = 0; p < props.size(); ++p) {
            values[p] = decodePly(mRecord.data() + at, props[p].type, big);
            at += plySize(props[p].type);
        }
        return;
    }
    for (std::size_t p = 0; p < props.size(); ++p) {
        if (!props[p].isList) {
            values[p] = readBinary(props[p].type);
            continue;
        }
        const std::string where = mFile.where();
        const double n = readBinary(props[p].countType);
        if (n < 0) throw InputError(mFile.path(), "negative PLY list length at " + where);
        values[p] = n;
        const auto count = static_cast<std::uint64_t>(n);
        // The items must be in the file: a corrupt count must not size a buffer.
        if (count >
            (mFile.size() - std::min(mFile.size(), mFile.offset())) / plySize(props[p].type)) {
            throw InputError(mFile.path(), "truncated: PLY list of " + std::to_string(count) +
                                               " items at " + where +
                                               " runs past the end of the file");
        }
        if (lists) {
            auto& items = (*lists)[p];
            items.resize(count);
            for (std::uint64_t i = 0; i < count; ++i) items[i] = readBinary(props[p].type);
        } else {
            mFile.seek(mFile.offset() + count * plySize(props[p].type));
        }
    }
}

void PlyRecordReader::nextAscii(std::span<double> values, std::vector<std::vector<double>>* lists) {
    do {
        if (!mFile.readLine(mLine)) {
            throw InputError(mFile.path(), "truncated: PLY element '" + mElement.name +
                                               "' ends after line " +
                                               std::to_string(mFile.lineNumber()) + " with " +
                                               std::to_string(mRemaining + 1) + " records missing");
        }
    } while (mLine.find_first_not_of(" \t") == std::string::npos);
    const char* at = mLine.data();
    const char* end = mLine.data() + mLine.size();
    auto number = [&](const PlyProperty& p) {
        while (at < end && (*at == ' ' || *at == '\t')) ++at;
        double v = 0.0;
        auto [ptr, ec] = std::from_chars(at, end, v);
        if (ec != std::errc() || (ptr < end && *ptr != ' ' && *ptr != '\t')) {
            throw InputError(mFile.path(), "line " + std::to_string(mFile.lineNumber()) +
                                               ": bad or missing value for PLY property '" +
                                               p.name + "'");
        }
        at = ptr;
        // A float property holds a float: "0.1" must give 0.1f, as in a binary file.
        return p.type == PlyType::Float32 ? static_cast<double>(static_cast<float>(v)) : v;
    };
    const auto& props = mElement.properties;
    for (std::size_t p = 0; p < props.size(); ++p) {
        if (!props[p].isList) {
            values[p] = number(props[p]);
            continue;
        }
        const double n = number(props[p]);
        // Each item takes at least two characters of the line ("1 "): a longer list, like a
        // negative, fractional or NaN length, is malformed and must not size a buffer.
        if (!(n >= 0 && n <= static_cast<double>(end - at + 1) / 2) || n != std::floor(n)) {
            char shown[32];
            std::snprintf(shown, sizeof shown, "%g", n);
            throw InputError(mFile.path(), "line " + std::to_string(mFile.lineNumber()) +
                                               ": list length " + shown +
                                               " is not a count of the items on the line");
        }
        values[p] = n;
        const auto count = static_cast<std::uint64_t>(n);
        std::vector<double>* items = lists ? &(*lists)[p] : nullptr;
        if (items) items->resize(count);
        for (std::uint64_t i = 0; i < count; ++i) {
            const double v = number(props[p]);
            if (items) (*items)[i] = v;
        }
    }
}

void PlyRecordReader::readRaw(unsigned char* dst, std::uint64_t count) {
    if (mEncoding == PlyEncoding::Ascii || mFixedBytes == 0) {
        throw InputError(mFile.path(), mWhat + " has no fixed-size binary records to read raw");
    }
    if (count > mRemaining) throw InputError(mFile.path(), "read past the last PLY record");
    mFile.readExact(dst, count * mFixedBytes, mWhat);
    mRemaining -= count;
}

void PlyRecordReader::skipRemaining() {
    if (mEncoding != PlyEncoding::Ascii && mFixedBytes > 0) {
        // By bytes, not records: a count of 2^60 must neither loop nor wrap the product.
        std::uint64_t bytes = 0;
        if (__builtin_mul_overflow(mRemaining, std::uint64_t{mFixedBytes}, &bytes) ||
            bytes > mFile.size() - std::min(mFile.size(), mFile.offset())) {
            throw InputError(mFile.path(), "truncated: " + mWhat + " declares " +
                                               std::to_string(mRemaining) +
                                               " more records than the file holds");
        }
        mFile.seek(mFile.offset() + bytes);
        mRemaining = 0;
        return;
    }
    if (mEncoding != PlyEncoding::Ascii && mElement.properties.empty()) {
        mRemaining = 0;  // records of no bytes: nothing to read, however many
        return;
    }
    std::vector<double> values(mElement.properties.size());
    while (mRemaining > 0) next(values);
}

}  // namespace vdbrecon
