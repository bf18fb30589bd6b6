// tbp: batch-process datasets through configured flow graphs, swap temporal-model plugins
// for ablations, profile per-stage latency. `tbp --help` lists the subcommands.
#include <torch/version.h>

#include <csignal>
#include <iostream>

#include "apps/tbp/commands.h"
#include "core/blas_threads.h"
#include "core/caching_cpu_allocator.h"
#include "core/registry.h"
#include "stages/stages.h"
#include "tbp_build_config.h"

int main(int argc, char** argv) {
  // Past a file-size limit (ulimit -f) the kernel's default is to kill the process; ignored,
  // the write fails with EFBIG instead and the file is named in an error like any full disk.
  std::signal(SIGXFSZ, SIG_IGN);
  tbp::ApplyDefaultBlasThreads();     // OpenBLAS's own pool would fight TBB and OpenMP (core/blas_threads.h)
  tbp::InstallCachingCpuAllocator();  // large tensors reused, not page-faulted in again (core/caching_cpu_allocator.h)
  tbp::stages::LinkBuiltinStages();
  if (tbp::Status s = tbp::NodeRegistry::Global().StartupStatus(); !s.ok()) {
    std::cerr << "tbp: broken build: " << s.message() << "\n";
    return 70;
  }
  CLI::App app("tbp: TBP-Former (CVPR 2023) as a dataflow pipeline on oneTBB flow graphs");
  app.set_version_flag("--version", std::string("tbp ") + TBP_VERSION + " (plugin ABI " +
                                        std::to_string(TBP_PLUGIN_ABI_VERSION) + "; LibTorch " + TORCH_VERSION +
                                        "; devices: " + TBP_BUILD_DEVICES + ")");
  app.require_subcommand(1);
  int exit_code = 0;
  tbp::app::AddListCommand(app, &exit_code);
  tbp::app::AddRunCommand(app, &exit_code);
  tbp::app::AddGenerateCommand(app, &exit_code);
  tbp::app::AddCheckCommand(app, &exit_code);
  tbp::app::AddLabelsCommand(app, &exit_code);
  tbp::app::AddInitCheckpointCommand(app, &exit_code);
  tbp::app::AddMetricsCommand(app, &exit_code);
  tbp::app::AddVisualizeCommand(app, &exit_code);
  tbp::app::AddEvalCommand(app, &exit_code);
  tbp::app::AddTrainCommand(app, &exit_code);
  tbp::app::AddAblateCommand(app, &exit_code);
  tbp::app::AddBenchCommand(app, &exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end here too, with success; any real parse error is a usage
    // error, exit code 2 like every other bad command line.
    return app.exit(e) == 0 ? 0 : 2;
  }
  return exit_code;
}
