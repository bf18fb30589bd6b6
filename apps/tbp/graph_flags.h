// The command-line options that name the graph a command works on (--graph, --overlay, --set),
// the run parameters nodes read (--param and its shorthands), and the plugin directories every
// resolved graph is searched with. Its own unit because run, eval, train, init-checkpoint and
// ablate all take these flags: registered here once, they read alike in every command's --help
// and resolve their graphs with the same plugin search.
#pragma once

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "core/graph_config.h"

namespace tbp::app {

// A command's --help wording of the graph flags; the defaults are the most common.
struct GraphFlagTexts {
  std::string graph_flag = "--graph";  // tbp ablate calls its base graph --base
  std::string graph = "Graph config (.pbtxt)";
  std::string overlay = "Overlay configs merged by node name, in order";
  std::string set = "Override one field: node.field=value";
};

// Registers, in this order, the graph flag (required) into sources->graph_path, --overlay into
// sources->overlay_paths, --set into sources->sets, --device into sources->device and
// --precision into sources->precision. `overlay_paths`, when given, takes --overlay's paths
// instead (tbp ablate makes one variant of each rather than merging them).
void AddGraphFlags(CLI::App* command, GraphSources* sources, const GraphFlagTexts& texts = {},
                   std::vector<std::string>* overlay_paths = nullptr);

// --param key=value into `params` (ExecuteRun checks the form).
void AddParamFlag(CLI::App* command, std::vector<std::string>* params);
// --dataroot, --version, --split and --checkpoint: shorthands for the parameters dataset and
// model nodes read, appended to `params` as key=value.
void AddParamShorthands(CLI::App* command, std::vector<std::string>* params);

// `sources` with the tool's own plugin directories (DefaultPluginDirs) after the ones it names.
GraphSources WithDefaultPluginDirs(GraphSources sources);

}  // namespace tbp::app
