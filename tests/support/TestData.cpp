#include "TestData.h"

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>

namespace vdbrecon::test {

namespace {

// Byte-order-explicit appends, written independently of the library's BinaryIo.h.
template <typename T>
void put(std::string& out, T value, bool big = false) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    if (big == (std::endian::native == std::endian::little)) std::reverse(b, b + sizeof(T));
    out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

template <typename T>
std::string num(T v) {
    char buf[40];
    auto [p, ec] = std::to_chars(buf, buf + sizeof(buf), v);
    return std::string(buf, p);
}

}  // namespace

TempDir::TempDir() {
    static int counter = 0;
    std::random_device rd;
    mPath = std::filesystem::temp_directory_path() /
            ("vdbrecon-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++) + "-" +
             std::to_string(rd()));
    std::filesystem::create_directories(mPath);
}

TempDir::~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(mPath, ec);
}

std::vector<std::string> TempDir::list() const {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(mPath)) {
        names.push_back(e.path().filename().string());
    }
    std::sort(names.begin(), names.end());
    return names;
}

std::vector<TestPoint> randomPoints(std::size_t n, std::uint64_t seed, const Vec3d& center,
                                    double extent) {
    std::mt19937_64 rng(seed);
    auto u = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
    std::vector<TestPoint> pts(n);
    for (auto& p : pts) {
        for (int a = 0; a < 3; ++a) p.position[a] = center[a] + (u() - 0.5) * extent;
        Vec3d d{u() - 0.5, u() - 0.5, u() - 0.5};
        double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        if (len < 1e-3) d = {0, 0, 1}, len = 1;
        for (int a = 0; a < 3; ++a) p.normal[a] = static_cast<float>(d[a] / len);
        for (auto& c : p.color) c = static_cast<std::uint8_t>(rng() & 0xff);
        p.intensity = static_cast<std::uint16_t>(rng() & 0xffff);
        p.classification = static_cast<std::uint8_t>(rng() % 32);
        p.label = static_cast<std::int32_t>(rng() % 100) - 1;
    }
    return pts;
}

TriangleMesh icosphere(int levels) {
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    std::vector<Vec3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                            {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                            {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    std::vector<std::array<std::uint32_t, 3>> f = {
        {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
        {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
        {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
    auto unit = [](Vec3d p) {
        const double l = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        return Vec3d{p[0] / l, p[1] / l, p[2] / l};
    };
    for (auto& p : v) p = unit(p);
    for (int l = 0; l < levels; ++l) {
        std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
        auto middle = [&](std::uint32_t a, std::uint32_t b) {
            const auto key = std::minmax(a, b);
            auto it = mid.find(key);
            if (it != mid.end()) return it->second;
            v.push_back(unit({v[a][0] + v[b][0], v[a][1] + v[b][1], v[a][2] + v[b][2]}));
            const auto i = static_cast<std::uint32_t>(v.size() - 1);
            mid.emplace(key, i);
            return i;
        };
        std::vector<std::array<std::uint32_t, 3>> next;
        for (const auto& [a, b, c] : f) {
            const std::uint32_t ab = middle(a, b), bc = middle(b, c), ca = middle(c, a);
            next.push_back({a, ab, ca});
            next.push_back({b, bc, ab});
            next.push_back({c, ca, bc});
            next.push_back({ab, bc, ca});
        }
        f = std::move(next);
    }
    TriangleMesh m;
    for (const auto& p : v) {
        m.positions.push_back({float(p[0]), float(p[1]), float(p[2])});
        m.normals.push_back({float(p[0]), float(p[1]), float(p[2])});
    }
    for (const auto& t3 : f) m.triangles.push_back(t3);
    return m;
}

TriangleMesh randomMesh(std::size_t vertices, std::size_t triangles, std::uint64_t seed,
                        bool normals, bool segments) {
    std::mt19937_64 rng(seed);
    auto u = [&] { return static_cast<float>(static_cast<double>(rng() >> 11) * 0x1.0p-53); };
    TriangleMesh m;
    for (std::size_t i = 0; i < vertices; ++i) {
        m.positions.push_back({u() * 10 - 5, u() * 10 - 5, u() * 10 - 5});
        if (normals) m.normals.push_back({0.6f, 0.0f, 0.8f});
    }
    for (std::size_t t = 0; t < triangles; ++t) {
        const auto a = static_cast<std::uint32_t>(rng() % vertices);
        const auto b = static_cast<std::uint32_t>((a + 1 + rng() % (vertices - 2)) % vertices);
        auto c = static_cast<std::uint32_t>(rng() % vertices);
        while (c == a || c == b) c = static_cast<std::uint32_t>((c + 1) % vertices);
        m.triangles.push_back({a, b, c});
        // Sorted runs of segments, as the extractor will produce them.
        if (segments) m.segments.push_back(static_cast<std::int32_t>(t * 5 / triangles) - 1);
    }
    return m;
}

void writePly(const std::filesystem::path& path, const std::vector<TestPoint>& pts,
              const PlyOptions& o) {
    struct Prop {
        std::string type, name;
        std::function<double(const TestPoint&)> get;
        bool list = false;
    };
    const std::string coord = o.doubleCoordinates ? "double" : "float";
    std::vector<Prop> props = {{coord, "x", [](const TestPoint& p) { return p.position[0]; }},
                               {coord, "y", [](const TestPoint& p) { return p.position[1]; }},
                               {coord, "z", [](const TestPoint& p) { return p.position[2]; }}};
    if (o.normals) {
        for (int a = 0; a < 3; ++a) {
            props.push_back({"float", std::string("n") + "xyz"[a],
                             [a](const TestPoint& p) { return double(p.normal[a]); }});
        }
    }
    if (o.colors) {
        const char* names[] = {"red", "green", "blue"};
        for (int a = 0; a < 3; ++a) {
            props.push_back(
                {"uchar", names[a], [a](const TestPoint& p) { return double(p.color[a]); }});
        }
    }
    if (o.intensity)
        props.push_back(
            {"ushort", "intensity", [](const TestPoint& p) { return double(p.intensity); }});
    if (o.labels)
        props.push_back({"int", "segment", [](const TestPoint& p) { return double(p.label); }});
    if (o.scrambled) {
        props.push_back({"short", "unknown_a", [](const TestPoint&) { return -7.0; }});
        props.push_back({"uint", "unknown_b", [](const TestPoint&) { return 4000000000.0; }});
        props.push_back({"uchar", "tags", [](const TestPoint&) { return 2.0; }, true});
        std::mt19937 rng(5);
        std::shuffle(props.begin(), props.end(), rng);
    }
    const bool ascii = o.encoding == "ascii";
    const bool big = o.encoding == "binary_big_endian";
    std::string s = "ply\nformat " + o.encoding + " 1.0\ncomment written by the test support\n";
    if (o.extraElements)
        s += "element camera 1\nproperty float view_px\nproperty list uchar int ids\n";
    s += "element vertex " + std::to_string(pts.size()) + "\n";
    for (const auto& p : props) {
        s += p.list ? "property list uchar " + p.type + " " + p.name + "\n"
                    : "property " + p.type + " " + p.name + "\n";
    }
    if (o.extraElements) s += "element face 1\nproperty list uchar int vertex_indices\n";
    s += "end_header\n";
    auto value = [&](const std::string& type, double v) {
        if (ascii) {
            if (type == "float")
                s += num(static_cast<float>(v));
            else if (type == "double")
                s += num(v);
            else
                s += num(static_cast<long long>(v));
            s += ' ';
            return;
        }
        if (type == "float")
            put(s, static_cast<float>(v), big);
        else if (type == "double")
            put(s, v, big);
        else if (type == "uchar")
            put(s, static_cast<std::uint8_t>(v), big);
        else if (type == "short")
            put(s, static_cast<std::int16_t>(v), big);
        else if (type == "ushort")
            put(s, static_cast<std::uint16_t>(v), big);
        else if (type == "int")
            put(s, static_cast<std::int32_t>(v), big);
        else if (type == "uint")
            put(s, static_cast<std::uint32_t>(v), big);
        else
            throw std::logic_error("type " + type);
    };
    auto endRecord = [&] {
        if (ascii) s.back() = '\n';
    };
    if (o.extraElements) {
        value("float", 1.5);
        value("uchar", 2);
        value("int", 11);
        value("int", 12);
        endRecord();
    }
    for (const auto& p : pts) {
        for (const auto& pr : props) {
            if (pr.list) {
                value("uchar", 2);
                value(pr.type, 1);
                value(pr.type, 2);
            } else {
                value(pr.type, pr.get(p));
            }
        }
        endRecord();
    }
    if (o.extraElements) {
        value("uchar", 3);
        for (int i = 0; i < 3; ++i) value("int", i);
        endRecord();
    }
    writeBytes(path, s);
}

void writeText(const std::filesystem::path& path, const std::vector<TestPoint>& pts,
               const TextOptions& o) {
    std::string s;
    const std::string sep(1, o.separator);
    if (o.countLine) s += std::to_string(pts.size()) + "\n";
    if (o.headerLine) {
        s += "x" + sep + "y" + sep + "z";
        if (o.normals) s += sep + "nx" + sep + "ny" + sep + "nz";
        if (o.intensityAndColor) s += sep + "intensity" + sep + "r" + sep + "g" + sep + "b";
        s += "\n";
    }
    for (const auto& p : pts) {
        s += num(p.position[0]) + sep + num(p.position[1]) + sep + num(p.position[2]);
        if (o.normals) {
            for (float n : p.normal) s += sep + num(n);
        }
        if (o.intensityAndColor) {
            s += sep + std::to_string(p.intensity);
            for (auto c : p.color) s += sep + std::to_string(c);
        }
        s += "\n";
    }
    writeBytes(path, s);
}

void writeLas(const std::filesystem::path& path, const std::vector<TestPoint>& pts,
              const LasOptions& o) {
    static constexpr std::uint16_t kBase[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
    static constexpr std::uint16_t kRgb[11] = {0, 0, 20, 28, 0, 28, 0, 30, 30, 0, 30};
    const std::uint16_t headerSize = o.versionMinor >= 4 ? 375 : o.versionMinor == 3 ? 235 : 227;
    const std::string vlrPayload = "test VLR payload";
    const std::uint32_t vlrBytes =
        o.withVlr ? 54 + static_cast<std::uint32_t>(vlrPayload.size()) : 0;
    const std::uint16_t recLen = kBase[o.pointFormat] + o.extraBytes;
    const bool extended = o.pointFormat >= 6;

    Vec3d mn{1e300, 1e300, 1e300}, mx{-1e300, -1e300, -1e300};
    for (const auto& p : pts) {
        for (int a = 0; a < 3; ++a) {
            mn[a] = std::min(mn[a], p.position[a]);
            mx[a] = std::max(mx[a], p.position[a]);
        }
    }
    std::string s = "LASF";
    put<std::uint16_t>(s, 0);  // file source id
    put<std::uint16_t>(s, 0);  // global encoding
    s.append(16, '\0');        // GUID
    s += char(1);
    s += char(o.versionMinor);
    std::string sys = "vdbrecon tests";
    sys.resize(32, '\0');
    s += sys;
    std::string sw = "TestData writeLas";
    sw.resize(32, '\0');
    s += sw;
    put<std::uint16_t>(s, 100);
    put<std::uint16_t>(s, 2026);
    put<std::uint16_t>(s, headerSize);
    put<std::uint32_t>(s, headerSize + vlrBytes);
    put<std::uint32_t>(s, o.withVlr ? 1 : 0);
    s += char(o.pointFormat);
    put<std::uint16_t>(s, recLen);
    // LAS 1.4 with formats 6-10 must leave the legacy counts at zero.
    const bool legacy = !(o.versionMinor >= 4 && extended);
    put<std::uint32_t>(s, legacy ? static_cast<std::uint32_t>(pts.size()) : 0);
    for (int i = 0; i < 5; ++i) put<std::uint32_t>(s, 0);
    for (double v : o.scale) put(s, v);
    for (double v : o.offset) put(s, v);
    for (int a = 0; a < 3; ++a) {
        put(s, mx[a]);
        put(s, mn[a]);
    }
    if (o.versionMinor >= 3) put<std::uint64_t>(s, 0);  // waveform data start
    if (o.versionMinor >= 4) {
        put<std::uint64_t>(s, 0);  // first EVLR
        put<std::uint32_t>(s, 0);  // EVLR count
        put<std::uint64_t>(s, pts.size());
        for (int i = 0; i < 15; ++i) put<std::uint64_t>(s, 0);
    }
    if (s.size() != headerSize) throw std::logic_error("LAS header size");
    if (o.withVlr) {
        put<std::uint16_t>(s, 0);
        std::string user = "vdbrecon_test";
        user.resize(16, '\0');
        s += user;
        put<std::uint16_t>(s, 42);
        put<std::uint16_t>(s, static_cast<std::uint16_t>(vlrPayload.size()));
        s.append(32, '\0');
        s += vlrPayload;
    }
    for (const auto& p : pts) {
        const std::size_t start = s.size();
        s.append(recLen, '\0');
        auto* r = reinterpret_cast<unsigned char*>(s.data() + start);
        for (int a = 0; a < 3; ++a) {
            const auto q =
                static_cast<std::int32_t>(std::llround((p.position[a] - o.offset[a]) / o.scale[a]));
            std::memcpy(r + 4 * a, &q, 4);
        }
        std::memcpy(r + 12, &p.intensity, 2);
        r[14] = 0x11;  // return 1 of 1
        if (extended) {
            r[15] = 0;
            r[16] = p.classification;
        } else {
            r[15] = p.classification | 0x20;  // a flag bit above the class must be masked
        }
        if (kRgb[o.pointFormat]) {
            for (int c = 0; c < 3; ++c) {
                const std::uint16_t v = static_cast<std::uint16_t>(p.color[c] * 257);
                std::memcpy(r + kRgb[o.pointFormat] + 2 * c, &v, 2);
            }
        }
        for (std::uint16_t e = 0; e < o.extraBytes; ++e) r[kBase[o.pointFormat] + e] = 0xAB;
    }
    writeBytes(path, s);
}

void writePcd(const std::filesystem::path& path, const std::vector<TestPoint>& pts,
              const PcdOptions& o) {
    // Entries in file order: the points, with NaN "no return" entries interleaved.
    struct Entry {
        const TestPoint* point;  // null for no return
    };
    std::vector<Entry> entries;
    for (std::size_t i = 0; i < pts.size(); ++i) {
        entries.push_back({&pts[i]});
        if (o.nanEvery && (i + 1) % o.nanEvery == 0) entries.push_back({nullptr});
    }
    std::size_t width = entries.size(), height = 1;
    if (o.width > 0) {
        width = o.width;
        height = (entries.size() + width - 1) / width;
        entries.resize(width * height, {nullptr});
    }
    const bool ascii = o.data == "ascii";
    std::string fields = "x y z", sizes = "4 4 4", types = "F F F";
    if (o.normals) fields += " normal_x normal_y normal_z", sizes += " 4 4 4", types += " F F F";
    if (o.colors) fields += " rgb", sizes += " 4", types += ascii ? " U" : " F";
    std::string s = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + fields +
                    "\nSIZE " + sizes + "\nTYPE " + types + "\nCOUNT" +
                    std::string(o.normals ? " 1 1 1" : "") + " 1 1 1" + (o.colors ? " 1" : "") +
                    "\nWIDTH " + std::to_string(width) + "\nHEIGHT " + std::to_string(height) +
                    "\nVIEWPOINT " + num(o.viewpoint[0]) + " " + num(o.viewpoint[1]) + " " +
                    num(o.viewpoint[2]) + " 1 0 0 0\nPOINTS " + std::to_string(entries.size()) +
                    "\nDATA " + o.data + "\n";
    const float nan = std::numeric_limits<float>::quiet_NaN();
    auto fieldValues = [&](const Entry& e) {
        std::vector<float> v;
        for (int a = 0; a < 3; ++a)
            v.push_back(e.point ? static_cast<float>(e.point->position[a]) : nan);
        if (o.normals) {
            for (int a = 0; a < 3; ++a) v.push_back(e.point ? e.point->normal[a] : nan);
        }
        if (o.colors) {
            const std::uint32_t c = e.point ? (std::uint32_t(e.point->color[0]) << 16) |
                                                  (std::uint32_t(e.point->color[1]) << 8) |
                                                  e.point->color[2]
                                            : 0;
            v.push_back(std::bit_cast<float>(c));
        }
        return v;
    };
    if (ascii) {
        for (const auto& e : entries) {
            const auto v = fieldValues(e);
            std::string line;
            for (std::size_t f = 0; f < v.size(); ++f) {
                if (f) line += ' ';
                if (o.colors && f + 1 == v.size()) {
                    line += std::to_string(std::bit_cast<std::uint32_t>(v[f]));
                } else {
                    line += std::isnan(v[f]) ? "nan" : num(v[f]);
                }
            }
            s += line + "\n";
        }
    } else {
        std::vector<std::vector<float>> rows;
        for (const auto& e : entries) rows.push_back(fieldValues(e));
        const std::size_t nf = rows.empty() ? 0 : rows[0].size();
        std::string raw;
        if (o.data == "binary") {
            for (const auto& r : rows) {
                for (float f : r) put(raw, f);
            }
            s += raw;
        } else {
            for (std::size_t f = 0; f < nf; ++f) {  // field-major
                for (const auto& r : rows) put(raw, r[f]);
            }
            const std::vector<unsigned char> in(raw.begin(), raw.end());
            const auto packed = lzfCompress(in);
            put<std::uint32_t>(s, static_cast<std::uint32_t>(packed.size()));
            put<std::uint32_t>(s, static_cast<std::uint32_t>(raw.size()));
            s.append(reinterpret_cast<const char*>(packed.data()), packed.size());
        }
    }
    writeBytes(path, s);
}

std::vector<unsigned char> lzfCompress(const std::vector<unsigned char>& in) {
    std::vector<unsigned char> out;
    const std::size_t n = in.size();
    std::vector<std::int64_t> table(1 << 14, -1);
    std::size_t literalStart = 0;
    auto flushLiterals = [&](std::size_t end) {
        while (literalStart < end) {
            const std::size_t run = std::min<std::size_t>(32, end - literalStart);
            out.push_back(static_cast<unsigned char>(run - 1));
            out.insert(out.end(), in.begin() + literalStart, in.begin() + literalStart + run);
            literalStart += run;
        }
    };
    std::size_t i = 0;
    while (i + 2 < n) {
        const std::uint32_t h = ((in[i] << 16) | (in[i + 1] << 8) | in[i + 2]) * 2654435761u >> 18;
        const std::int64_t cand = table[h];
        table[h] = static_cast<std::int64_t>(i);
        if (cand >= 0 && i - cand <= 8192 && std::memcmp(&in[cand], &in[i], 3) == 0) {
            std::size_t len = 3;
            while (i + len < n && len < 264 && in[cand + len] == in[i + len]) ++len;
            flushLiterals(i);
            const std::size_t off = i - cand - 1;
            const std::size_t l = len - 2;
            if (l < 7) {
                out.push_back(static_cast<unsigned char>((l << 5) | (off >> 8)));
            } else {
                out.push_back(static_cast<unsigned char>((7 << 5) | (off >> 8)));
                out.push_back(static_cast<unsigned char>(l - 7));
            }
            out.push_back(static_cast<unsigned char>(off & 0xff));
            i += len;
            literalStart = i;
            continue;
        }
        ++i;
    }
    flushLiterals(n);
    return out;
}

std::string readBytes(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

void writeBytes(const std::filesystem::path& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write " + path.string());
}

}  // namespace vdbrecon::test
