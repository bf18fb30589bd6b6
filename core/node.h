// Node: the unit of work in a graph, and the contexts the runtime hands it.
//
// Lifecycle (MediaPipe's, docs/engine.md):
//   Open    once per run, before any packet; reads options, loads weights.
//   Process once per input bundle (one packet per input port, same sample), or, for a
//           source (no inputs), repeatedly until it returns StopStatus().
//   Reset   for ordered nodes: before the first sample of each new scene.
//   Close   once per run if Open succeeded, also after an error anywhere in the graph.
// A node is thread-compatible: the runtime never calls one instance concurrently unless its
// contract allows concurrency, in which case Process must be safe to run concurrently
// (stateless after Open). Errors are returned as Status, never thrown; the runtime still
// catches what LibTorch, OpenCV or protobuf throw and names the node and sample.
#pragma once

#include <google/protobuf/message.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/contract.h"
#include "core/packet.h"
#include "core/status.h"

namespace tbp {

// Settings of one run that every node may read: command-line values such as
// "dataroot", "version", "split", "checkpoint", and where outputs go.
struct RunParams {
  std::string output_dir;
  std::map<std::string, std::string> values;

  // The value of `key`, or `fallback` when unset.
  std::string Get(const std::string& key, const std::string& fallback = "") const;
};

class OpenContext {
 public:
  OpenContext(std::string node_name, const google::protobuf::Message* options, const RunParams* params)
      : node_name_(std::move(node_name)), options_(options), params_(params) {}

  const std::string& node_name() const { return node_name_; }
  const RunParams& params() const { return *params_; }

  // The node's options as its contract's type (defaults when the config sets none).
  template <typename OptionsMessage>
  const OptionsMessage& Options() const {
    if (const auto* typed = dynamic_cast<const OptionsMessage*>(options_)) return *typed;
    return OptionsMessage::default_instance();
  }

 private:
  std::string node_name_;
  const google::protobuf::Message* options_;
  const RunParams* params_;
};

class ProcessContext {
 public:
  // Built by the runtime. `inputs` holds one packet per input port, in contract order.
  ProcessContext(const std::string* node_name, const NodeContract* contract, std::vector<PacketPtr> inputs,
                 PacketMeta meta);
  // For nodes whose contract GatherParts(): every part of the sample, per input port.
  ProcessContext(const std::string* node_name, const NodeContract* contract, std::vector<std::vector<PacketPtr>> parts,
                 PacketMeta meta);

  const std::string& node_name() const { return *node_name_; }

  // The sample being processed: for a source, a fresh meta whose `sequence` is set and
  // whose sample fields the source fills in; otherwise the inputs' meta.
  const PacketMeta& meta() const { return meta_; }
  PacketMeta& mutable_meta() { return meta_; }

  // The packet on input port `tag`. The tag must be in the contract (checked at build).
  const Packet& Input(const std::string& tag) const { return *InputPtr(tag); }
  PacketPtr InputPtr(const std::string& tag) const;
  const std::vector<PacketPtr>& inputs() const { return inputs_; }
  // All parts of input `tag`, in part order (gathering nodes); {Input(tag)} otherwise.
  const std::vector<PacketPtr>& InputParts(const std::string& tag) const;

  // A new packet carrying this sample's meta, to fill and Emit.
  Packet NewPacket() const;

  // Sends `packet` on output port `tag`. Every output port must receive at least one
  // packet per Process call; several packets on one port are a fan-out, numbered
  // part 0..n-1 of n by the runtime (e.g. one packet per camera, gathered later).
  Status Emit(const std::string& tag, Packet packet);
  Status Emit(const std::string& tag, PacketPtr packet);

  // Runtime side: what was emitted, per output port.
  std::vector<std::vector<PacketPtr>>& emitted() { return emitted_; }

 private:
  const std::string* node_name_;
  const NodeContract* contract_;
  std::vector<PacketPtr> inputs_;
  std::vector<std::vector<PacketPtr>> parts_;
  PacketMeta meta_;
  std::vector<std::vector<PacketPtr>> emitted_;
};

class CloseContext {
 public:
  explicit CloseContext(std::string node_name) : node_name_(std::move(node_name)) {}
  const std::string& node_name() const { return node_name_; }

 private:
  std::string node_name_;
};

class Node {
 public:
  virtual ~Node() = default;
  virtual Status Open(OpenContext& ctx) { return OkStatus(); }
  virtual Status Process(ProcessContext& ctx) = 0;
  virtual Status Reset() { return OkStatus(); }
  virtual Status Close(CloseContext& ctx) { return OkStatus(); }
  // Sources: how many samples they will emit, if known after Open (progress and ETA).
  virtual int64_t SizeHint() const { return -1; }
  // Sources: the samples they have not emitted yet, as (sample token, scene token), in the
  // order they would have come. Asked once when a run stops early (an interrupt), so that
  // the manifest records them as cancelled; empty when the source cannot say.
  virtual std::vector<std::pair<std::string, std::string>> PendingSamples() const { return {}; }
};

}  // namespace tbp
