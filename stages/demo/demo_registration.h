// The engine demo's nodes and the tests' nodes (stages/demo/: Scale, Split, Add, RunningMean,
// TensorOp and their TensorOp implementations, SyntheticTensorSource, FaultInjectNode). They
// exercise the engine, not the model, so they are not part of tbp: libtbp_demo_nodes is linked
// by the tests and benchmarks that use them (which register them with RegisterDemoNodesOnce),
// and a graph of them (configs/demo.pbtxt) loads them from the tree as the plugin
// libtbp_demo.so (stages/demo/demo_plugin.cc). Neither library is installed.
#pragma once

#include "core/plugin_api.h"

namespace tbp::stages {

// Registers every node and implementation above through `registrar` (a plugin's, or one a
// test binary makes); a failure (a name already taken) is the registrar's status.
void RegisterDemoNodes(PluginRegistrar& registrar);

// For a test or benchmark binary that links libtbp_demo_nodes: the first call registers them
// as from `origin` and every call returns that first registration's status (later calls'
// `origin` is not used).
Status RegisterDemoNodesOnce(const std::string& origin);

}  // namespace tbp::stages
