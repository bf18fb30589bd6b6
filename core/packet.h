// Packet: what travels along a stream.
//
// A packet is immutable once emitted and is shared, never copied, between consumers
// (std::shared_ptr<const Packet>). Its tensors are torch::Tensor handles, so a 400 MB
// tensor costs an edge the same as a 4 KB one (docs/engine.md). The same content, with the
// bytes filled in, serializes to tbp.PacketProto (core/tensor_codec.h).
//
// A packet may instead be the *failure record* of its sample: when a node fails on a
// sample under the SKIP_SAMPLE policy, the runtime sends failure packets downstream in
// place of real outputs, so ordered nodes, joins and sinks still see every sequence
// number and the manifest can say which node failed and why.
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "proto/packet.pb.h"
#include "proto/tensor.pb.h"

namespace google::protobuf {
class Message;
}

namespace tbp {

// One tensor of a packet with its description. `spec`'s dtype and shape are filled from
// the tensor when serialized; name, layout, frame index and camera are set by the node.
struct NamedTensor {
  TensorSpec spec;
  at::Tensor tensor;
};

struct PacketFailure {
  std::string node;    // name of the node that failed
  std::string reason;  // its status, e.g. "DATA_LOSS: truncated JPEG samples/CAM_FRONT/x.jpg"
};

class Packet {
 public:
  PacketMeta meta;
  std::vector<NamedTensor> tensors;
  // Optional structured payload, e.g. a tbp.SampleRef.
  std::shared_ptr<const google::protobuf::Message> message;
  // Set on failure records (see above).
  std::shared_ptr<const PacketFailure> failure;

  bool failed() const { return failure != nullptr; }

  // Adds a tensor named `name`; returns *this for chaining.
  Packet& Add(const std::string& name, at::Tensor tensor, const std::string& layout = "");
  Packet& Add(NamedTensor entry);

  // The tensor named `name`, or NotFound listing the names this packet has.
  StatusOr<at::Tensor> Get(const std::string& name) const;
  const NamedTensor* Find(const std::string& name) const;

  // The payload as message type M, or nullptr if absent or of another type.
  template <typename M>
  const M* MessageAs() const {
    return dynamic_cast<const M*>(message.get());
  }
};

using PacketPtr = std::shared_ptr<const Packet>;

}  // namespace tbp
