// Model parts: the LibTorch modules that graph nodes run, built the same way by the node
// (in Open, which the trainer calls too) and by `tbp init-checkpoint` (model/graph_model.h).
//
//   Parts      One module per model node, named by the part prefix it has in a checkpoint.
//              The built-in nodes' parts: backbone, encoder (PoseSync or lift-splat),
//              map_head, temporal, heads; a plugin's node registers its own.
//   Registry   A node type that owns a part registers a builder with
//              TBP_REGISTER_MODEL_PART(NodeClass, "part", BuildFn); BuildFn gets the node's
//              options message (its contract's type) and returns the module. A plugin's node
//              registers itself and its part at once in its entry point with
//              RegisterModelNode<NodeClass>(registrar, "NodeClass", "part", BuildFn). Several
//              node types may share a part name (PoseSync and lift-splat are both
//              "encoder"); one node type owns at most one part.
//   Seeding    BuildSeededPart seeds LibTorch's generator with seed + hash(part) before the
//              builder runs (under one process-wide lock), so a part's initial weights depend
//              on its options and seed only, not on which node opened first.
//   Loading    PrepareModelPart (for a node's Open): build seeded; with the run's
//              --checkpoint load the part's tensors from it (the rules of
//              model/checkpoint.h), else log that the weights are seeded. The module is returned in
//              eval mode, on the run's device (core/device.h, RunDevice).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/node.h"
#include "core/plugin_api.h"
#include "core/registry.h"
#include "core/status.h"
#include "model/names/model_namespace.h"

namespace google::protobuf {
class Message;
}

namespace tbp::model {

using ModulePtr = std::shared_ptr<torch::nn::Module>;
using ModelPartBuilder = std::function<StatusOr<ModulePtr>(const google::protobuf::Message& options)>;

struct ModelPartInfo {
  std::string node_type;  // e.g. "BackboneNode"
  std::string part;       // e.g. "backbone"
  ModelPartBuilder build;
};

class ModelPartRegistry {
 public:
  static ModelPartRegistry& Global();
  // Errors: a node type that already owns a part, a part name that is empty or holds a '.'
  // (the separator of a checkpoint's tensor names), no builder.
  Status Register(ModelPartInfo info);
  // For TBP_REGISTER_MODEL_PART: Register, a failure written to stderr (a built-in's mistake).
  bool RegisterAtStartup(ModelPartInfo info);
  const ModelPartInfo* Find(const std::string& node_type) const;  // null when not a model node
  // Every registered part name (the checkpoint prefixes this process knows), sorted, unique.
  std::vector<std::string> PartNames() const;

 private:
  mutable std::mutex mutex_;
  std::deque<ModelPartInfo> parts_;  // a deque: Find's pointers survive later registrations
};

// For a plugin's entry point (core/plugin_api.h): registers node class `NodeClass` as
// `node_type` and the model part `part` it owns, built by `build`. A failure of either is the
// plugin's failure, reported by the loader with the library's name.
//   TBP_PLUGIN_ENTRY(registrar) {
//     RegisterModelNode<BevResidualNode>(registrar, "BevResidualNode", "bev_refine", BuildBlock);
//   }
template <typename NodeClass>
void RegisterModelNode(PluginRegistrar& registrar, const std::string& node_type, const std::string& part,
                       ModelPartBuilder build) {
  registrar.AddNode(NodeTypeInfo{node_type, &NodeClass::Contract, [] { return std::make_unique<NodeClass>(); }, ""});
  registrar.Record("model part " + part + " of " + node_type,
                   ModelPartRegistry::Global().Register(ModelPartInfo{node_type, part, std::move(build)}));
}

// Builds `info`'s module with LibTorch's generator seeded from `seed` and the part name.
StatusOr<ModulePtr> BuildSeededPart(const ModelPartInfo& info, const google::protobuf::Message& options, int64_t seed);

// Runs `build` with LibTorch's generator seeded from `seed` and `part`, under the process-wide
// lock (for nodes that must keep more than the module, e.g. a temporal-model implementation).
Status RunSeeded(const std::string& part, int64_t seed, const std::function<Status()>& build);

// The loading half of PrepareModelPart: from the run's `checkpoint` parameter when set (errors
// name the node and the file), else a log line that the weights are seeded; then eval mode, and
// the module moved to the run's device.
Status LoadPartOrKeepSeeded(const OpenContext& ctx, torch::nn::Module& module, const std::string& part, int64_t seed);

// For a node's Open: the registered part of `node_type`, seeded with `seed`, loaded from the
// run's `checkpoint` parameter when set; eval mode. Errors name the node and the file.
StatusOr<ModulePtr> PrepareModelPart(const OpenContext& ctx, const std::string& node_type,
                                     const google::protobuf::Message& options, int64_t seed);

}  // namespace tbp::model

#define TBP_MODEL_PART_CONCAT_(a, b) a##b
#define TBP_REGISTER_MODEL_PART(Class, part, build_fn)                                \
  [[maybe_unused]] static const bool TBP_MODEL_PART_CONCAT_(tbp_model_part_, Class) = \
      ::tbp::model::ModelPartRegistry::Global().RegisterAtStartup(::tbp::model::ModelPartInfo{#Class, part, build_fn})
