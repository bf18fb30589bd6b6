// The graph flags' registration and the plugin search every resolved graph shares (graph_flags.h).
#include "apps/tbp/graph_flags.h"

namespace tbp::app {

void AddGraphFlags(CLI::App* command, GraphSources* sources, const GraphFlagTexts& texts,
                   std::vector<std::string>* overlay_paths) {
  command->add_option(texts.graph_flag, sources->graph_path, texts.graph)->required();
  command->add_option("--overlay", overlay_paths != nullptr ? *overlay_paths : sources->overlay_paths, texts.overlay);
  command->add_option("--set", sources->sets, texts.set);
  command->add_option("--device", sources->device,
                      "Where the model runs: cpu, cuda or cuda:N (executor.device; wins over --set)");
  command->add_option("--precision", sources->precision,
                      "FP32, or BF16 (CUDA autocast; a CUDA device only) (executor.precision; wins over --set)");
}

void AddParamFlag(CLI::App* command, std::vector<std::string>* params) {
  command->add_option("--param", *params, "Run parameter key=value that nodes may read");
}

void AddParamShorthands(CLI::App* command, std::vector<std::string>* params) {
  for (const char* key : {"dataroot", "version", "split", "checkpoint"}) {
    command->add_option_function<std::string>(
        std::string("--") + key, [key, params](const std::string& v) { params->push_back(std::string(key) + "=" + v); },
        std::string("Same as --param ") + key + "=VALUE");
  }
}

GraphSources WithDefaultPluginDirs(GraphSources sources) {
  const std::vector<std::string> dirs = DefaultPluginDirs();
  sources.plugin_dirs.insert(sources.plugin_dirs.end(), dirs.begin(), dirs.end());
  return sources;
}

}  // namespace tbp::app
