// The whole model a graph describes: every node that owns a model part, built exactly as the
// node builds it in Open (same options, same seed), in the graph's topological order (the
// trainer's). Used by `tbp init-checkpoint` and the paper benchmark's part checks, so a
// checkpoint written from a graph loads into that graph's nodes name for name.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "model/model_part.h"
#include "model/names/model_namespace.h"
#include "proto/graph.pb.h"

namespace tbp::model {

struct GraphModelPart {
  std::string node_name;  // the graph's node
  std::string part;       // checkpoint prefix
  ModulePtr module;
};

// The seed a model node's options carry (field init.seed; 1 when the options have none).
int64_t InitSeedOf(const google::protobuf::Message& options);

// Errors: the graph's own (BuildGraph), a model part owned by two nodes, a node whose options
// do not build.
StatusOr<std::vector<GraphModelPart>> BuildGraphModel(const GraphConfig& config);

}  // namespace tbp::model
