// `tbp init-checkpoint --graph G [--overlay O]... [--set k=v]... --out FILE`: builds every
// model part of the graph as its nodes would (same options and seeds) and writes them as one
// checkpoint (model/checkpoint.h). A run with `--checkpoint FILE` then reproduces a
// seeded run bit for bit; the trainer starts from the same file. Exit codes: 0 written,
// 2 bad command line or config, 1 the model did not build or the file could not be written.
#include <iostream>

#include "apps/tbp/commands.h"
#include "apps/tbp/graph_flags.h"
#include "core/graph_config.h"
#include "model/checkpoint.h"
#include "model/graph_model.h"

namespace tbp::app {
namespace {

struct InitCheckpointArgs {
  GraphSources sources;
  std::string out;
};

int InitCheckpointMain(InitCheckpointArgs args) {
  auto config = ResolveGraph(WithDefaultPluginDirs(args.sources));
  if (!config.ok()) {
    std::cerr << "tbp init-checkpoint: " << config.status().message() << "\n";
    return 2;
  }
  auto parts = model::BuildGraphModel(*config);
  if (!parts.ok()) {
    std::cerr << "tbp init-checkpoint: " << parts.status().message() << "\n";
    return 1;
  }
  if (parts->empty()) {
    std::cerr << "tbp init-checkpoint: graph " << args.sources.graph_path << " has no model nodes\n";
    return 2;
  }
  model::CheckpointParts named;
  int64_t count = 0;
  for (const auto& p : *parts) {
    named.emplace_back(p.part, p.module.get());
    for (const auto& t : p.module->parameters()) count += t.numel();
    std::cout << p.part << " (node '" << p.node_name << "')\n";
  }
  if (Status s = model::WriteCheckpoint(args.out, named); !s.ok()) {
    std::cerr << "tbp init-checkpoint: " << s.message() << "\n";
    return 1;
  }
  std::cout << "wrote " << args.out << ": " << parts->size() << " parts, " << count << " parameters\n";
  return 0;
}

}  // namespace

void AddInitCheckpointCommand(CLI::App& app, int* exit_code) {
  auto* cmd = app.add_subcommand("init-checkpoint", "Write a graph's seeded model weights as one checkpoint");
  static InitCheckpointArgs args;
  AddGraphFlags(cmd, &args.sources);
  cmd->add_option("--out", args.out, "Checkpoint file to write")->required();
  cmd->callback([exit_code] { *exit_code = InitCheckpointMain(args); });
}

}  // namespace tbp::app
