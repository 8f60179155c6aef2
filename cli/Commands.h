#pragma once
// Each subcommand registers its option table on the app and returns the action to run when
// it was chosen. Actions return the exit code; errors propagate as exceptions to main().

#include <CLI/CLI.hpp>
#include <functional>

namespace vdbrecon::cli {

struct Command {
    CLI::App* app;             ///< the subcommand's option table
    std::function<int()> run;  ///< runs it; returns the exit code
};

Command addInfoCommand(CLI::App& app);
Command addConvertCommand(CLI::App& app);
Command addDemoCommand(CLI::App& app);
Command addMeshCommand(CLI::App& app);
Command addCheckCommand(CLI::App& app);
Command addReconstructCommand(CLI::App& app);
Command addSplatCommand(CLI::App& app);

}  // namespace vdbrecon::cli
