#pragma once
/// @file Error.h
/// @brief The project's exception types. Every module throws these (they live in the bottom
/// module so that all layers share them); only the command line catches them and maps each
/// type to a documented exit code.

#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>

namespace vdbrecon {

/// @brief Base of every error vdbrecon throws on purpose.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// @brief Input that is malformed, unsupported or semantically unusable (exit code 2).
///
/// An error caused by one setting names it by its field in the library's settings structs
/// (setting(), e.g. "fillHolesVoxels"), so that a front end can point at its own option for
/// it; the message itself speaks of the setting in words, never of a command-line flag.
class InputError : public Error {
public:
    using Error::Error;
    /// @brief Message of the form "FILE: PROBLEM", so every report names the file.
    InputError(const std::filesystem::path& file, const std::string& problem)
        : Error(file.string() + ": " + problem) {}
    /// @brief @p inner's message prefixed by @p file, keeping its setting.
    InputError(const std::filesystem::path& file, const InputError& inner)
        : Error(file.string() + ": " + inner.what()), mSetting(inner.mSetting) {}

    /// @brief An error about the setting named @p setting (a settings field name).
    static InputError ofSetting(std::string setting, const std::string& problem) {
        InputError e(problem);
        e.mSetting = std::move(setting);
        return e;
    }
    /// @brief As ofSetting(), with "FILE: " before the message.
    static InputError ofSetting(std::string setting, const std::filesystem::path& file,
                                const std::string& problem) {
        InputError e(file, problem);
        e.mSetting = std::move(setting);
        return e;
    }

    /// @brief The settings field that caused the error; empty when none did.
    const std::string& setting() const { return mSetting; }

private:
    std::string mSetting;
};

/// @brief The operating system refused a file operation: open, read, write, rename (exit 3).
class IoError : public Error {
public:
    using Error::Error;
    IoError(const std::filesystem::path& file, const std::string& problem)
        : Error(file.string() + ": " + problem) {}
};

/// @brief A resource limit was hit: memory, a configured limit, disk space (exit code 4).
class ResourceError : public Error {
public:
    using Error::Error;
};

/// @brief The work ran and found nothing: no surface in the points or the volume (exit code
/// 8). Nothing is written unless the caller asked for empty results.
class EmptyResultError : public Error {
public:
    using Error::Error;
};

}  // namespace vdbrecon
