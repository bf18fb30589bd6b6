// Typed tensor ports: the tensors a port carries, declared in a node's contract, checked
// between producer and consumer when a graph is built (core/graph_builder.h) and on every
// packet a node receives (core/input_tensor.h, CheckInputTensors).
//
//   Text     "bev: compute[T+1, C_bev, X, Y]; frame_valid?: uint8[T+1]"   tensors, ';' between
//              name?    optional: checked when present, never required
//              dtype    float32, float64, float16, bfloat16, uint8, int8, int16, int32, int64,
//                       bool; compute (the executor's compute dtype, float32 today, so a graph
//                       of another compute dtype type-checks too); any
//              dims     a number (fixed) or a symbol; the contract's binding gives a symbol a
//                       size from the node's options (C_bev = in_channels), else it is free
//            "...IN" / "[F]...IN" (outputs only): every tensor that arrives on input port IN
//              rides along, each with the axes in brackets put in front (a gather's parts);
//              "...IN without a, b": all but those.
//            "" (nothing declared): a generic port, e.g. a dump or a demo node's; it
//              requires nothing and promises nothing.
//   Devices  A port says nothing of the device: the same graph runs on a CPU or a GPU.
//   Binding  ContractBinding: symbol sizes, and per port a text that replaces the declared
//            one for these options (PoseSync's feat0..feat{levels-1}; a buffer's WARP window).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/status.h"

namespace tbp {

struct TensorDim {
  std::string symbol;  // "C_bev", "T+1"; empty for a number
  int64_t size = -1;   // > 0: fixed or bound; -1: free
};

struct TensorType {
  std::string name;
  std::string dtype;  // a dtype name, "compute" or "any"
  std::vector<TensorDim> dims;
  bool optional = false;
};

struct PortTensors {
  std::vector<TensorType> tensors;
  // False when the port may carry tensors nobody declared (a generic port, or one that passes
  // an undeclared port's tensors on): a consumer's need for a tensor not listed is then
  // unproven rather than an error.
  bool complete = false;
  // "...IN" before resolution: the input port whose tensors ride along, with the axes put in
  // front of each.
  std::string passes;
  std::vector<TensorDim> passes_prefix;
  std::vector<std::string> passes_without;

  bool declared() const { return complete || !tensors.empty() || !passes.empty(); }
  const TensorType* Find(const std::string& name) const;
};

// What a contract's binding gives for one node's options.
struct ContractBinding {
  std::map<std::string, int64_t> dims;       // symbol -> size
  std::map<std::string, std::string> ports;  // port tag -> the text that replaces its declaration
};

inline constexpr const char* kComputeDtype = "compute";
inline constexpr const char* kAnyTensorDtype = "any";

// Parses a port's text (above). Errors name the offending item.
StatusOr<PortTensors> ParsePortTensors(const std::string& text);

// The port's text for these options: symbols bound, "compute" kept (ResolvedDtype compares).
StatusOr<PortTensors> BindPortTensors(const std::string& text, const ContractBinding& binding);

// "compute" as `compute_dtype`, anything else as itself.
std::string ResolvedDtype(const std::string& dtype, const std::string& compute_dtype);

// "compute[T+1, 32, X, Y]": bound sizes as numbers, free dims by symbol.
std::string TensorTypeText(const TensorType& type);
// "bev: compute[T+1, 32, X, Y]; frame_valid?: uint8[T+1]", with "..." when not complete.
std::string PortTensorsText(const PortTensors& port);

}  // namespace tbp
