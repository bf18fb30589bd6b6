// Subcommands of the `tbp` tool. Each Add* function registers its CLI11 subcommand and
// the callback that runs it; a callback's exit code lands in `*exit_code`.
#pragma once

#include <CLI/CLI.hpp>

namespace tbp::app {

void AddListCommand(CLI::App& app, int* exit_code);
void AddRunCommand(CLI::App& app, int* exit_code);
void AddCheckCommand(CLI::App& app, int* exit_code);
void AddGenerateCommand(CLI::App& app, int* exit_code);
void AddLabelsCommand(CLI::App& app, int* exit_code);
void AddInitCheckpointCommand(CLI::App& app, int* exit_code);

}  // namespace tbp::app
