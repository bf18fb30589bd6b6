// Taking a tensor from an input packet: the one way a node reads and checks its inputs.
//
//   TBP_ASSIGN_OR_RETURN(at::Tensor states,
//                        InputTensor(ctx.Input(kStatesIn), kStatesIn, "states", at::kFloat,
//                                    {{"T'+1"}, {"C_state", channels}, {"X"}, {"Y"}}));
//
// Contract: the tensor `name` of `packet`, which arrived on input `port`, is returned when it
// is present and defined, has `dtype` (any dtype with kAnyDtype) and dims.size() dimensions,
// each of its fixed size (> 0) or of any positive size (-1). Otherwise InvalidArgument (NotFound
// when absent) whose message starts with "input <port>: " and names the tensor, what was
// expected and what came, e.g.
//   input STATES: tensor 'states' must be float32 [T'+1, 4, X, Y], got Float [3, 8, 6, 5]
// The runtime prefixes a node's error with the node's name and the sample's token, so the full
// message names node, sample, port and tensor.
#pragma once

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/contract.h"
#include "core/packet.h"
#include "core/port_types.h"
#include "core/status.h"

namespace tbp {

// One expected dimension: a fixed size (> 0) or any positive size (-1), named for messages.
struct Dim {
  const char* name;
  int64_t size = -1;
};

inline constexpr std::optional<at::ScalarType> kAnyDtype = std::nullopt;

// "[T+1, 256, X, Y]": fixed sizes as numbers, free ones by name.
std::string DimsText(const std::vector<Dim>& dims);

// The tbp.DType name in lower case ("float32", "uint8", "bool", ...), else LibTorch's name.
std::string DtypeText(at::ScalarType dtype);

StatusOr<at::Tensor> InputTensor(const Packet& packet, const std::string& port, const std::string& name,
                                 std::optional<at::ScalarType> dtype, const std::vector<Dim>& dims);

// The packets of one node call against the node's input types (BuiltNode::input_types, for its
// options): on each port every packet (each part, for a node that gathers parts) has every
// non-optional tensor its port declares, and each declared tensor present has its dtype
// ("compute" as `compute_dtype`), rank and known sizes. A free symbol takes the size it first
// has among the call's tensors, so the ports' X and Y must agree. The runtime runs this before
// Process, so a node reads what its contract declares without checking it again. Messages as
// InputTensor's: "input MAP: tensor 'hdmap' must be float32 [n_map, 7, 5], got Float [2, 6, 5]".
//
// Model tensors (the "compute" ones) must also be on `compute_device`, the run's device, except
// on an input the contract lets take them from the host (NodeContract::UploadsInput): a model
// tensor that reaches the host between two model nodes in a GPU run costs two copies a sample,
// so it fails the sample: "input BEV: tensor 'bev' is a model tensor on cpu, the run's device is
// cuda:0 (a node before this one moved it off the device)".
Status CheckInputTensors(const NodeContract& contract, const std::vector<PortTensors>& types,
                         const std::vector<std::vector<PacketPtr>>& packets, const std::string& compute_dtype,
                         c10::Device compute_device = c10::Device(c10::DeviceType::CPU));

// The same check on the batched tensors of `tbp train`'s model path (model/batched_node.h):
// a declared tensor's last dims are its port's, after any leading axes (batch, window frame,
// camera), and a tensor the port carries after an activation may come raw as <name>_logits:
// "input STATES: tensor 'states' must be float32 [..., T'+1, 64, X, Y], got Float [1, 5, 32, 4,
// 3]". The trainer runs it before each node's ForwardBatch.
Status CheckBatchTensors(const NodeContract& contract, const std::vector<PortTensors>& types,
                         const std::vector<std::map<std::string, at::Tensor>>& batches,
                         const std::string& compute_dtype,
                         c10::Device compute_device = c10::Device(c10::DeviceType::CPU));

}  // namespace tbp
