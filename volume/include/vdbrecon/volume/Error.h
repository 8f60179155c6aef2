#pragma once
/// @file Error.h
/// @brief The project's exception types. Every module throws these (they live in the bottom
/// module so that all layers share them); only the command line catches them and maps each
/// type to a documented exit code.

#include <filesystem>
#include <stdexcept>
#include <string>

namespace vdbrecon {

/// @brief Base of every error vdbrecon throws on purpose.
class Error : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// @brief Input that is malformed, unsupported or semantically unusable (exit code 2).
class InputError : public Error {
public:
    using Error::Error;
    /// @brief Message of the form "FILE: PROBLEM", so every report names the file.
    InputError(const std::filesystem::path& file, const std::string& problem)
        : Error(file.string() + ": " + problem) {}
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

}  // namespace vdbrecon
