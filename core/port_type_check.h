// The tensor types of a graph's ports (core/port_types.h), resolved per node and checked along
// every stream when BuildGraph runs.
//
//   Resolve  In topological order: a node's input types are its declared (or bound) texts; its
//            output types the same, with a "...IN" pass replaced by the types of what arrives
//            on IN (each tensor with the pass's axes put in front).
//   Check    For each consumer input: every non-optional tensor it declares is sent by the
//            producer (unproven, not an error, when the producer's port is not complete), with
//            the same dtype ("compute" as the executor's compute dtype; "any" matches all), the
//            same rank and equal sizes where both sides know them. A problem names the stream,
//            both nodes and ports, and the tensor.
#pragma once

#include <string>
#include <vector>

#include "core/graph_builder.h"

namespace tbp {

// The executor's compute dtype: the dtype "compute" stands for.
inline constexpr const char* kExecutorComputeDtype = "float32";

// A node's input types for its options, as the runtime checks them (the graph-free half of
// the resolution, for tests that drive one node). Errors name the node type and the port.
StatusOr<std::vector<PortTensors>> ResolveInputTypes(const std::string& node_type, const NodeContract& contract,
                                                     const google::protobuf::Message* options);

// Fills every node's input_types and output_types; one problem per mismatch.
void ResolveAndCheckTensorTypes(ValidatedGraph* graph, std::vector<std::string>* problems);

}  // namespace tbp
