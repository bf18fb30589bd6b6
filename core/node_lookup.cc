#include "core/node_lookup.h"

namespace tbp {

std::vector<const NodeConfig*> NodesOfType(const GraphConfig& config, const std::string& type) {
  std::vector<const NodeConfig*> nodes;
  for (const NodeConfig& n : config.node()) {
    if (n.type() == type) nodes.push_back(&n);
  }
  return nodes;
}

bool HasNodeOfType(const GraphConfig& config, const std::string& type) { return !NodesOfType(config, type).empty(); }

StatusOr<const NodeConfig*> TheNodeOfType(const GraphConfig& config, const std::string& type, const std::string& who) {
  const std::vector<const NodeConfig*> nodes = NodesOfType(config, type);
  TBP_RET_CHECK(!nodes.empty(), who << " needs a " << type << " in the graph; '" << config.name() << "' has none");
  TBP_RET_CHECK(nodes.size() == 1, who << " needs exactly one " << type << "; graph '" << config.name() << "' has '"
                                       << nodes[0]->name() << "' and '" << nodes[1]->name() << "'");
  return nodes[0];
}

}  // namespace tbp
