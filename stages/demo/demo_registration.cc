#include "stages/demo/demo_registration.h"

#include <mutex>

#include "stages/demo/demo_nodes.h"
#include "stages/demo/fault_inject_node.h"
#include "stages/demo/synthetic_tensor_source.h"

namespace tbp::stages {
namespace {

template <typename NodeClass>
NodeTypeInfo InfoOf(const char* name) {
  return NodeTypeInfo{name, &NodeClass::Contract, [] { return std::make_unique<NodeClass>(); }, ""};
}

}  // namespace

void RegisterDemoNodes(PluginRegistrar& registrar) {
  registrar.AddNode(InfoOf<SyntheticTensorSource>("SyntheticTensorSource"));
  registrar.AddNode(InfoOf<ScaleNode>("ScaleNode"));
  registrar.AddNode(InfoOf<SplitNode>("SplitNode"));
  registrar.AddNode(InfoOf<AddNode>("AddNode"));
  registrar.AddNode(InfoOf<RunningMeanNode>("RunningMeanNode"));
  registrar.AddNode(InfoOf<TensorOpNode>("TensorOpNode"));
  registrar.AddNode(InfoOf<FaultInjectNode>("FaultInjectNode"));
  AddDemoTensorOps(registrar);
}

Status RegisterDemoNodesOnce(const std::string& origin) {
  static std::once_flag once;
  static Status status;
  std::call_once(once, [&] {
    PluginRegistrar registrar(origin);
    RegisterDemoNodes(registrar);
    status = registrar.status();
  });
  return status;
}

}  // namespace tbp::stages
