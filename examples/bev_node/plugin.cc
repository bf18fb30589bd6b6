// The plugin's registration: the node type and the model part it owns, in one call
// (model/model_part.h), so `tbp run`, `tbp train`, `tbp eval` and `tbp init-checkpoint` all
// know the node and its checkpoint prefix once the library is loaded.
#include "bev_residual_node.h"
#include "core/plugin_api.h"
#include "model/model_part.h"

TBP_PLUGIN_ENTRY(registrar) {
  using tbp::example::BevResidualNode;
  tbp::model::RegisterModelNode<BevResidualNode>(registrar, BevResidualNode::kType, BevResidualNode::kPart,
                                                 tbp::example::BuildBevResidualBlock);
}
