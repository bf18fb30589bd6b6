// GraphConfig -> ValidatedGraph: every check that can fail before a sample runs.
//
// Checks (each problem is reported with the node, and field or stream, it concerns; all
// problems are reported together, one per line): duplicate or empty node names, unknown
// node types, options of the wrong type, malformed "TAG:stream" entries, tags the node's
// contract does not have, unconnected ports, a stream produced twice, produced by nobody
// or consumed by nobody, port type mismatches, cycles, concurrency overrides the contract
// forbids, and anything but exactly one source node. Then the registered graph checks:
// options of two connected nodes that must agree (see RegisterGraphCheck).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/contract.h"
#include "core/registry.h"
#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp {

struct PortRef {
  int node = -1;  // index into ValidatedGraph::nodes
  int port = -1;  // port index in that node's contract
};

struct BuiltNode {
  std::string name;
  std::string type;
  NodeContract contract;
  NodeFactory factory;
  std::shared_ptr<const google::protobuf::Message> options;  // null when the type takes none
  int max_concurrency = 1;                                   // resolved: contract, then config override (0 = unlimited)
  std::vector<std::string> input_streams;                    // per contract input port
  std::vector<std::string> output_streams;                   // per contract output port
  std::vector<PortRef> sources;                              // producer of each input port
  std::vector<std::vector<PortRef>> consumers;               // consumers of each output port
  // The tensors of each port for this node's options (core/port_type_check.h): what each
  // input needs (checked on every packet) and what each output sends.
  std::vector<PortTensors> input_types, output_types;
};

struct ValidatedGraph {
  GraphConfig config;
  std::vector<BuiltNode> nodes;  // in topological order: producers before consumers
  int source = -1;               // index of the source node
  std::vector<int> sinks;        // nodes without outputs
};

StatusOr<ValidatedGraph> BuildGraph(const GraphConfig& config);

// A check across the nodes of a graph that has passed the checks above: options of two
// nodes that must agree (the image size a decoder writes and an encoder projects into, a
// BEV grid, channel and frame counts), where a mismatch would run and be silently wrong.
// It returns one problem per line, naming both nodes and fields. BuildGraph runs every
// registered check; built-in stages register theirs at load (stages/option_agreement.cc),
// plugins may register from their entry point. Thread-safe.
using GraphCheck = std::function<Status(const ValidatedGraph&)>;
bool RegisterGraphCheck(const std::string& name, GraphCheck check);

// The nodes downstream of node `from` (indices into graph.nodes), following streams.
std::vector<int> DownstreamNodes(const ValidatedGraph& graph, int from);

}  // namespace tbp
