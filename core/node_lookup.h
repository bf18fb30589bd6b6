// Finding a graph's nodes by what they are: by registered type in a config, or by options
// type in a built graph (a plugin may register its own type for the same options). The one
// place commands, the trainer and the benchmarks look a node up, so "the graph has none" and
// "the graph has several" read alike everywhere and name the graph, the nodes and who asked.
#pragma once

#include <string>
#include <vector>

#include "core/graph_config.h"
#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp {

// The config's nodes of registered type `type`, in config order.
std::vector<const NodeConfig*> NodesOfType(const GraphConfig& config, const std::string& type);
bool HasNodeOfType(const GraphConfig& config, const std::string& type);

// The config's one node of `type`. who: what needs it ("tbp eval"), for the error when the
// graph has none or several.
StatusOr<const NodeConfig*> TheNodeOfType(const GraphConfig& config, const std::string& type, const std::string& who);

// The options of the config's one node of `type`, unpacked to Options (defaults when absent).
template <typename Options>
StatusOr<Options> OptionsOfTheNodeOfType(const GraphConfig& config, const std::string& type, const std::string& who) {
  TBP_ASSIGN_OR_RETURN(const NodeConfig* node, TheNodeOfType(config, type, who));
  TBP_ASSIGN_OR_RETURN(std::unique_ptr<google::protobuf::Message> unpacked, UnpackNodeOptions(*node));
  const auto* options = dynamic_cast<const Options*>(unpacked.get());
  TBP_RET_CHECK(options != nullptr, "node '" << node->name() << "' (" << type << ") has options of type "
                                             << unpacked->GetDescriptor()->full_name() << ", not "
                                             << Options::descriptor()->full_name());
  return *options;
}

// The one node of a built graph (core/graph_builder.h's ValidatedGraph: a `config` and
// `nodes` with `name` and `options`) whose options are an Options, whatever its registered
// type. role: what the node is, for the error ("temporal model"); who: what needs it.
template <typename Options, typename Graph>
StatusOr<const Options*> TheNodeWithOptions(const Graph& graph, const std::string& role, const std::string& who) {
  const Options* found = nullptr;
  std::string names;
  for (const auto& node : graph.nodes) {
    const auto* typed = dynamic_cast<const Options*>(node.options.get());
    if (typed == nullptr) continue;
    names += (names.empty() ? "'" : ", '") + node.name + "'";
    if (found != nullptr) {
      return InvalidArgumentError(StrCat() << "graph '" << graph.config.name() << "' has several " << role << " ("
                                           << names << ", options " << Options::descriptor()->full_name() << "); "
                                           << who << " needs one");
    }
    found = typed;
  }
  TBP_RET_CHECK(found != nullptr, "graph '" << graph.config.name() << "' has no " << role << " (a node with options "
                                            << Options::descriptor()->full_name() << "); " << who << " needs one");
  return found;
}

}  // namespace tbp
