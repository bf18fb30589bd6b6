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
#include <optional>
#include <string>
#include <vector>

#include "core/packet.h"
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

}  // namespace tbp
