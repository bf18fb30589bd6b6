// Reading graph configs: parse a .pbtxt, merge overlays, apply --set overrides.
//
// Overlay semantics (merged by node name, in the order given):
//   * executor / profiler: fields the overlay sets override the base's.
//   * plugin: appended unless the base lists the same path.
//   * node with a base node's name: `remove: true` deletes it; otherwise fields the
//     overlay sets override: `node` (a new type drops the base's options), the stream
//     lists (replaced as a whole when the overlay lists any), `max_concurrency`, and
//     `options` (merged field by field when of the same type, repeated fields replaced;
//     replaced when of another type).
//   * node with a new name: appended.
// --set "target.field[.sub]=value" sets one field: target is a node name (the field is
// in its options message, or `max_concurrency`), `executor` or `profiler`. Strings need
// no quotes; lists are written [a, b]; messages { ... }.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp {

// Parses protobuf text. Errors read "<file>:<line>:<col>: node '<name>': <problem>" when
// the problem lies inside a node block.
StatusOr<GraphConfig> ParseGraphText(const std::string& text, const std::string& filename);
StatusOr<GraphConfig> LoadGraphFile(const std::string& path);

// The `plugin { path: ... }` entries of a config, read without resolving option types,
// so plugins can be loaded before the options they define are parsed.
StatusOr<std::vector<std::string>> ScanPluginPaths(const std::string& text, const std::string& filename);

Status MergeOverlay(GraphConfig* base, const GraphConfig& overlay);
Status ApplySet(GraphConfig* config, const std::string& assignment);

// A node's options as a typed message (its contract's type; defaults when absent).
StatusOr<std::unique_ptr<google::protobuf::Message>> UnpackNodeOptions(const NodeConfig& node);

struct GraphSources {
  std::string graph_path;
  std::vector<std::string> overlay_paths;
  std::vector<std::string> sets;
  // `--device`: executor.device, applied after the sets (empty = the config's own).
  std::string device;
  // `--precision`: executor.precision ("fp32" or "bf16", either case), after the sets too.
  std::string precision;
  // Extra directories to look for plugins in (after each config's own directory).
  std::vector<std::string> plugin_dirs;
};

// Loads the plugins every config names, then parses, merges and applies sets. Plugin
// paths in the result are the resolved absolute paths.
StatusOr<GraphConfig> ResolveGraph(const GraphSources& sources);

// Directory of the running executable, and its ../lib (where plugins are built).
std::vector<std::string> DefaultPluginDirs();

}  // namespace tbp
