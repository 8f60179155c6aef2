#pragma once
/// @file Report.h
/// @brief What a run did: per-stage wall times, counts, values, and non-fatal warnings. The
/// library fills it and never prints; the command line renders it or writes it as JSON.

#include <chrono>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace vdbrecon {

class Report {
public:
    struct Stage {
        std::string name;
        double seconds = 0.0;
        std::uint64_t peakRssBytes = 0;  ///< the process's peak RSS when the stage ended
    };

    /// @brief Records a finished stage (stages keep the order in which they were added) with
    /// the peak RSS so far, which bounds the memory of the stages up to this one.
    void addStage(std::string name, double seconds);
    /// @brief Sets (or replaces) an integer figure such as "points_read".
    void setCount(const std::string& name, std::int64_t value);
    /// @brief Sets (or replaces) a real figure such as "voxel_size".
    void setValue(const std::string& name, double value);
    /// @brief Sets (or replaces) a text figure such as "input".
    void setText(const std::string& name, std::string value);
    void warn(std::string message);
    /// @brief Sets (or replaces) a structured section, given as JSON text (an object or an
    /// array), that toJson() puts under @p name (for example the clusters of a segmentation).
    /// @throw std::invalid_argument when @p json does not parse.
    void setSection(const std::string& name, std::string json);

    const std::vector<Stage>& stages() const { return mStages; }
    const std::vector<std::string>& warnings() const { return mWarnings; }

    /// @brief Integer figure @p name, or @p fallback when it was never set.
    std::int64_t count(const std::string& name, std::int64_t fallback = 0) const;
    /// @brief Real figure @p name, or @p fallback when it was never set.
    double value(const std::string& name, double fallback = 0.0) const;
    /// @brief Text figure @p name, or an empty string when it was never set.
    std::string text(const std::string& name) const;

    /// @brief The report as a JSON object with keys "stages", "counts", "values", "texts",
    /// "warnings", the sections in the order set, and "peak_rss_bytes" (read when called).
    std::string toJson() const;

private:
    std::vector<Stage> mStages;
    std::vector<std::pair<std::string, std::int64_t>> mCounts;
    std::vector<std::pair<std::string, double>> mValues;
    std::vector<std::pair<std::string, std::string>> mTexts;
    std::vector<std::string> mWarnings;
    std::vector<std::pair<std::string, std::string>> mSections;
};

/// @brief Times a scope and adds it to a report as one stage when it ends.
class ScopedStage {
public:
    ScopedStage(Report& report, std::string name)
        : mReport(report), mName(std::move(name)), mStart(std::chrono::steady_clock::now()) {}
    ~ScopedStage() {
        const std::chrono::duration<double> d = std::chrono::steady_clock::now() - mStart;
        mReport.addStage(std::move(mName), d.count());
    }
    ScopedStage(const ScopedStage&) = delete;
    ScopedStage& operator=(const ScopedStage&) = delete;

private:
    Report& mReport;
    std::string mName;
    std::chrono::steady_clock::time_point mStart;
};

/// @brief Peak resident set size of this process so far, in bytes (0 where unknown).
std::uint64_t peakRssBytes();

}  // namespace vdbrecon
