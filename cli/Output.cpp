#include "Output.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "Commands.h"
#include "vdbrecon/base/AtomicFile.h"

namespace vdbrecon::cli {

namespace {

std::string fixed(double v, int digits) {
    char buf[64];
    std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
    return buf;
}

std::string vec(const Vec3d& v) {
    // Millimetres at georeferenced magnitudes: 3 decimals suffice for metres and feet.
    return "(" + fixed(v[0], 3) + ", " + fixed(v[1], 3) + ", " + fixed(v[2], 3) + ")";
}

std::string attributeList(const PointAttributes& a) {
    std::string s;
    auto add = [&](bool on, const char* name) {
        if (!on) return;
        if (!s.empty()) s += ", ";
        s += name;
    };
    add(a.normals, "normals");
    add(a.colors, "colors");
    add(a.intensity, "intensity");
    add(a.classification, "classification");
    add(a.labels, "labels");
    return s.empty() ? "none" : s;
}

}  // namespace

void printSummary(std::ostream& out, const FileSummary& s) {
    const bool mesh = s.kind == FileSummary::Kind::Mesh;
    out << "file:        " << s.path.string() << "\n";
    out << "kind:        " << (mesh ? "mesh" : "point cloud") << "\n";
    out << "format:      " << s.format << "\n";
    out << "size:        " << s.fileBytes << " bytes\n";
    if (mesh) {
        out << "vertices:    " << s.vertexCount << "\n";
        out << "triangles:   " << s.triangleCount << "\n";
        out << "normals:     " << (s.meshHasNormals ? "yes" : "no") << "\n";
        out << "segments:    " << (s.meshHasSegments ? "yes" : "no") << "\n";
    } else {
        const PointFileInfo& info = *s.points;
        out << "points:      " << s.pointCount;
        if (info.declaredPoints) out << " (header declares " << *info.declaredPoints << ")";
        out << "\n";
        if (s.skippedNoReturn > 0)
            out << "no-return:   " << s.skippedNoReturn << " skipped (NaN)\n";
        if (s.skippedInvalid > 0) out << "invalid:     " << s.skippedInvalid << " skipped\n";
        out << "attributes:  " << attributeList(info.attributes) << "\n";
        out << "properties: ";
        for (const auto& p : info.properties) out << " " << p;
        out << "\n";
        if (info.sensorOrigin) out << "sensor:      " << vec(*info.sensorOrigin) << "\n";
    }
    if (s.bounds.empty()) {
        out << "bounds:      empty\n";
    } else {
        const Vec3d ext{s.bounds.max[0] - s.bounds.min[0], s.bounds.max[1] - s.bounds.min[1],
                        s.bounds.max[2] - s.bounds.min[2]};
        out << "bounds min:  " << vec(s.bounds.min) << "\n";
        out << "bounds max:  " << vec(s.bounds.max) << "\n";
        out << "extent:      " << vec(ext) << "\n";
    }
    if (s.points && !s.points->facts.empty()) {
        out << "header:\n";
        for (const auto& [k, v] : s.points->facts) out << "  " << k << ": " << v << "\n";
    }
    const double mb = static_cast<double>(s.fileBytes) / 1e6;
    out << "read in:     " << fixed(s.readSeconds, 3) << " s";
    if (s.readSeconds > 0) {
        out << " (" << fixed(mb / s.readSeconds, 1) << " MB/s";
        if (!mesh) {
            out << ", " << fixed(static_cast<double>(s.pointCount) / s.readSeconds / 1e6, 2)
                << " M points/s";
        }
        out << ")";
    }
    out << "\n";
}

std::string summaryJson(const FileSummary& s) {
    nlohmann::ordered_json j;
    const bool mesh = s.kind == FileSummary::Kind::Mesh;
    j["file"] = s.path.string();
    j["kind"] = mesh ? "mesh" : "point_cloud";
    j["format"] = s.format;
    j["bytes"] = s.fileBytes;
    if (mesh) {
        j["vertices"] = s.vertexCount;
        j["triangles"] = s.triangleCount;
        j["normals"] = s.meshHasNormals;
        j["segments"] = s.meshHasSegments;
    } else {
        const PointFileInfo& info = *s.points;
        j["points"] = s.pointCount;
        if (info.declaredPoints) j["declared_points"] = *info.declaredPoints;
        j["skipped_no_return"] = s.skippedNoReturn;
        j["skipped_invalid"] = s.skippedInvalid;
        j["attributes"] = {{"normals", info.attributes.normals},
                           {"colors", info.attributes.colors},
                           {"intensity", info.attributes.intensity},
                           {"classification", info.attributes.classification},
                           {"labels", info.attributes.labels}};
        j["properties"] = info.properties;
        if (info.sensorOrigin) j["sensor_origin"] = *info.sensorOrigin;
        nlohmann::ordered_json facts = nlohmann::ordered_json::object();
        for (const auto& [k, v] : info.facts) facts[k] = v;
        j["header"] = facts;
    }
    if (!s.bounds.empty()) j["bounds"] = {{"min", s.bounds.min}, {"max", s.bounds.max}};
    j["read_seconds"] = s.readSeconds;
    return j.dump(2);
}

void printWarnings(const Report& report) {
    for (const auto& w : report.warnings()) std::cerr << "warning: " << w << "\n";
}

void writeReport(const Report& report, const std::filesystem::path& path) {
    if (path.empty()) return;
    Report withHeap = report;
    withHeap.setText("heap", heapPages());
    withHeap.setCount("huge_page_bytes", static_cast<std::int64_t>(hugePageBytes()));
    AtomicFile file(path);
    file.stream() << withHeap.toJson() << "\n";
    file.commit();
}

std::function<void(const TileProgress&)> tileProgressPrinter() {
    const bool terminal = ::isatty(STDERR_FILENO) == 1;
    auto last = std::make_shared<std::chrono::steady_clock::time_point>();
    auto lastStage = std::make_shared<std::string>();
    return [terminal, last, lastStage](const TileProgress& p) {
        const auto now = std::chrono::steady_clock::now();
        const bool finished = p.total > 0 && p.done >= p.total;
        const bool newStage = p.stage != *lastStage;
        if (newStage && terminal && !lastStage->empty()) std::fputc('\n', stderr);
        *lastStage = p.stage;
        const double rate = p.seconds > 0 ? static_cast<double>(p.points) / p.seconds : 0.0;
        const double fraction =
            p.total > 0 ? std::min(1.0, static_cast<double>(p.done) / static_cast<double>(p.total))
                        : 0.0;
        const double eta = fraction > 0 ? p.seconds * (1.0 - fraction) / fraction : 0.0;
        char figures[160];
        if (p.stage == "bucket") {
            std::snprintf(figures, sizeof figures, "%.1f M points read, %.2f M points/s",
                          static_cast<double>(p.done) / 1e6, rate / 1e6);
        } else if (p.points > 0) {
            std::snprintf(figures, sizeof figures, "%llu/%llu tiles, %.2f M points/s, %.0f s left",
                          static_cast<unsigned long long>(p.done),
                          static_cast<unsigned long long>(p.total), rate / 1e6, eta);
        } else {
            std::snprintf(figures, sizeof figures, "%llu/%llu tiles, %.0f s left",
                          static_cast<unsigned long long>(p.done),
                          static_cast<unsigned long long>(p.total), eta);
        }
        if (terminal) {
            constexpr int kWidth = 30;
            const int filled = static_cast<int>(fraction * kWidth);
            std::string bar(static_cast<std::size_t>(filled), '#');
            bar.resize(kWidth, '.');
            std::fprintf(stderr, "\r%-6s [%s] %s   ", p.stage.c_str(), bar.c_str(), figures);
            if (finished) std::fputc('\n', stderr);
            std::fflush(stderr);
            if (finished) lastStage->clear();
            return;
        }
        if (!newStage && !finished && now - *last < std::chrono::seconds(10)) return;
        *last = now;
        std::fprintf(stderr, "%s: %s (%.0f s)\n", p.stage.c_str(), figures, p.seconds);
    };
}

}  // namespace vdbrecon::cli
