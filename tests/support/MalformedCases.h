#pragma once
// Malformed point files, shared by the library tests (InputError with the right message) and
// the command-line tests (exit code 2, message on stderr, no output file).

#include <filesystem>
#include <string>
#include <vector>

namespace vdbrecon::test {

struct MalformedCase {
    std::string name;            // test-friendly identifier
    std::filesystem::path file;  // written by makeMalformedCases()
    std::string phrase;          // must appear in the error message
};

/// Writes every malformed file into @p folder and describes them.
std::vector<MalformedCase> makeMalformedCases(const std::filesystem::path& folder);

}  // namespace vdbrecon::test
