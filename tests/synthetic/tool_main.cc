// A stand-in `tbp` with only the `generate` and `check` subcommands, so that
// apps/tbp/generate_command.cc and check_command.cc run end to end without LibTorch (the real
// tool links them too).
#include <CLI/CLI.hpp>

namespace tbp::app {
void AddGenerateCommand(CLI::App& app, int* exit_code);
void AddCheckCommand(CLI::App& app, int* exit_code);
}  // namespace tbp::app

int main(int argc, char** argv) {
  CLI::App app("tbp generate and check stand-in for tests");
  app.require_subcommand(1);
  int exit_code = 0;
  tbp::app::AddGenerateCommand(app, &exit_code);
  tbp::app::AddCheckCommand(app, &exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // The project's convention: a bad command line exits 2 (help exits 0).
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  return exit_code;
}
