#include "vdbrecon/engine/Report.h"

#include <sys/resource.h>

#include <stdexcept>

#include <nlohmann/json.hpp>

namespace vdbrecon {

namespace {
template <typename T>
void setNamed(std::vector<std::pair<std::string, T>>& list, const std::string& name, T value) {
    for (auto& [key, v] : list) {
        if (key == name) {
            v = std::move(value);
            return;
        }
    }
    list.emplace_back(name, std::move(value));
}
}  // namespace

void Report::addStage(std::string name, double seconds) {
    mStages.push_back({std::move(name), seconds, peakRssBytes()});
}

void Report::setCount(const std::string& name, std::int64_t value) {
    setNamed(mCounts, name, value);
}

void Report::setValue(const std::string& name, double value) {
    setNamed(mValues, name, value);
}

void Report::setText(const std::string& name, std::string value) {
    setNamed(mTexts, name, std::move(value));
}

void Report::warn(std::string message) {
    mWarnings.push_back(std::move(message));
}

void Report::setSection(const std::string& name, std::string json) {
    if (!nlohmann::json::accept(json))
        throw std::invalid_argument("report section '" + name + "' is not JSON");
    setNamed(mSections, name, std::move(json));
}

namespace {
template <typename T>
T findNamed(const std::vector<std::pair<std::string, T>>& list, const std::string& name,
            T fallback) {
    for (const auto& [key, v] : list) {
        if (key == name) return v;
    }
    return fallback;
}
}  // namespace

std::int64_t Report::count(const std::string& name, std::int64_t fallback) const {
    return findNamed(mCounts, name, fallback);
}

double Report::value(const std::string& name, double fallback) const {
    return findNamed(mValues, name, fallback);
}

std::string Report::text(const std::string& name) const {
    return findNamed(mTexts, name, std::string());
}

std::string Report::toJson() const {
    // ordered_json keeps the insertion order, so reports read in pipeline order.
    nlohmann::ordered_json j;
    j["stages"] = nlohmann::ordered_json::array();
    for (const auto& s : mStages) {
        j["stages"].push_back(
            {{"name", s.name}, {"seconds", s.seconds}, {"peak_rss_bytes", s.peakRssBytes}});
    }
    j["counts"] = nlohmann::ordered_json::object();
    for (const auto& [k, v] : mCounts) j["counts"][k] = v;
    j["values"] = nlohmann::ordered_json::object();
    for (const auto& [k, v] : mValues) j["values"][k] = v;
    j["texts"] = nlohmann::ordered_json::object();
    for (const auto& [k, v] : mTexts) j["texts"][k] = v;
    j["warnings"] = mWarnings;
    for (const auto& [k, v] : mSections) j[k] = nlohmann::ordered_json::parse(v);
    j["peak_rss_bytes"] = peakRssBytes();
    return j.dump(2);
}

std::uint64_t peakRssBytes() {
    rusage usage{};
    if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
    return static_cast<std::uint64_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

}  // namespace vdbrecon
