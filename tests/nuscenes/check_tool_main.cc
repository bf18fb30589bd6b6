// A stand-in `tbp` with only the `check` subcommand, so that apps/tbp/check_command.cc is
// compiled and its exit codes tested without LibTorch (the real tool links it too).
#include <CLI/CLI.hpp>

namespace tbp::app {
void AddCheckCommand(CLI::App& app, int* exit_code);
}

int main(int argc, char** argv) {
  CLI::App app("tbp check stand-in for tests");
  app.require_subcommand(1);
  int exit_code = 0;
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
