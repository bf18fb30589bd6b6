#include "model/graph_model.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include "core/graph_builder.h"

namespace tbp::model {

int64_t InitSeedOf(const google::protobuf::Message& options) {
  const google::protobuf::FieldDescriptor* init = options.GetDescriptor()->FindFieldByName("init");
  if (init == nullptr || init->type() != google::protobuf::FieldDescriptor::TYPE_MESSAGE) return 1;
  const google::protobuf::Message& init_message = options.GetReflection()->GetMessage(options, init);
  const google::protobuf::FieldDescriptor* seed = init_message.GetDescriptor()->FindFieldByName("seed");
  if (seed == nullptr || seed->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_INT64) return 1;
  return init_message.GetReflection()->GetInt64(init_message, seed);
}

StatusOr<std::vector<GraphModelPart>> BuildGraphModel(const GraphConfig& config) {
  TBP_ASSIGN_OR_RETURN(const ValidatedGraph graph, BuildGraph(config));
  std::vector<GraphModelPart> parts;
  for (const BuiltNode& node : graph.nodes) {
    const ModelPartInfo* info = ModelPartRegistry::Global().Find(node.type);
    if (info == nullptr) continue;
    for (const GraphModelPart& p : parts) {
      TBP_RET_CHECK(p.part != info->part, "nodes '" << p.node_name << "' and '" << node.name
                                                    << "' both own model part '" << info->part << "'");
    }
    TBP_RET_CHECK(node.options != nullptr,
                  "node '" << node.name << "' owns model part '" << info->part << "' but its type takes no options");
    StatusOr<ModulePtr> module = BuildSeededPart(*info, *node.options, InitSeedOf(*node.options));
    if (!module.ok()) {
      return Status(module.status().code(), StrCat() << "node '" << node.name << "': " << module.status().message());
    }
    parts.push_back({node.name, info->part, *module});
  }
  return parts;
}

}  // namespace tbp::model
