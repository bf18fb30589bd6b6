#include "core/port_type_check.h"

#include <algorithm>
#include <map>

namespace tbp {
namespace {

std::string NodeLabel(const BuiltNode& node) { return "node '" + node.name + "' (" + node.type + ")"; }

std::string Names(const PortTensors& port) {
  std::string s;
  for (const TensorType& t : port.tensors) s += (s.empty() ? "" : ", ") + t.name;
  return s.empty() ? "no tensors" : s;
}

StatusOr<PortTensors> BoundPort(const std::string& node_type, const NodeContract& contract, const PortSpec& port,
                                const ContractBinding& binding, bool input) {
  StatusOr<PortTensors> bound = BindPortTensors(contract.PortText(port, binding), binding);
  if (!bound.ok()) {
    return InvalidArgumentError(StrCat() << node_type << " " << (input ? "input " : "output ") << port.tag << ": "
                                         << bound.status().message());
  }
  TBP_RET_CHECK(!input || bound->passes.empty(),
                node_type << " input " << port.tag << ": only an output passes another port's tensors on");
  return bound;
}

// What an output sends: its declared tensors, after what its "...IN" pass carries.
StatusOr<PortTensors> ResolvedOutput(const ValidatedGraph& graph, const BuiltNode& node, const PortSpec& port,
                                     PortTensors declared) {
  if (declared.passes.empty()) return declared;
  const int in = node.contract.InputIndex(declared.passes);
  TBP_RET_CHECK(in >= 0, node.type << " output " << port.tag << " passes input " << declared.passes
                                   << ", which it does not have");
  const PortRef source = node.sources[in];
  PortTensors out;
  if (source.node >= 0) {
    const PortTensors& arriving = graph.nodes[source.node].output_types[source.port];
    out.complete = arriving.complete;
    for (TensorType t : arriving.tensors) {
      if (declared.Find(t.name) != nullptr) continue;  // the node replaces it
      const auto& dropped = declared.passes_without;
      if (std::find(dropped.begin(), dropped.end(), t.name) != dropped.end()) continue;
      t.dims.insert(t.dims.begin(), declared.passes_prefix.begin(), declared.passes_prefix.end());
      out.tensors.push_back(std::move(t));
    }
  }
  for (TensorType& t : declared.tensors) out.tensors.push_back(std::move(t));
  return out;
}

// The first disagreement of what a producer sends and a consumer needs, or "".
std::string Disagreement(const TensorType& sent, const TensorType& needed) {
  const std::string sent_dtype = ResolvedDtype(sent.dtype, kExecutorComputeDtype);
  const std::string needed_dtype = ResolvedDtype(needed.dtype, kExecutorComputeDtype);
  if (sent_dtype != kAnyTensorDtype && needed_dtype != kAnyTensorDtype && sent_dtype != needed_dtype) {
    return "dtype " + sent_dtype + ", not " + needed_dtype;
  }
  if (sent.dims.size() != needed.dims.size()) {
    return StrCat() << sent.dims.size() << " dims, not " << needed.dims.size();
  }
  for (size_t d = 0; d < sent.dims.size(); ++d) {
    if (sent.dims[d].size > 0 && needed.dims[d].size > 0 && sent.dims[d].size != needed.dims[d].size) {
      const std::string& symbol = needed.dims[d].symbol.empty() ? sent.dims[d].symbol : needed.dims[d].symbol;
      return StrCat() << "dim " << d << (symbol.empty() ? "" : " (" + symbol + ")") << " is " << sent.dims[d].size
                      << ", not " << needed.dims[d].size;
    }
  }
  return "";
}

// A node's free symbols, sized by what arrives: the first size each takes and where from.
struct ArrivedSizes {
  std::map<std::string, std::pair<int64_t, std::string>> sizes;
};

void CheckInput(const ValidatedGraph& graph, const BuiltNode& node, int port, ArrivedSizes* arrived,
                std::vector<std::string>* problems) {
  const PortRef source = node.sources[port];
  if (source.node < 0) return;
  const BuiltNode& producer = graph.nodes[source.node];
  const PortTensors& sent = producer.output_types[source.port];
  const std::string& in_tag = node.contract.inputs()[port].tag;
  const std::string& out_tag = producer.contract.outputs()[source.port].tag;
  const std::string stream = node.input_streams[port];
  for (const TensorType& needed : node.input_types[port].tensors) {
    const TensorType* found = sent.Find(needed.name);
    if (found == nullptr) {
      if (needed.optional || !sent.complete) continue;
      problems->push_back(StrCat() << "stream '" << stream << "': " << NodeLabel(node) << " input " << in_tag
                                   << " needs tensor '" << needed.name << "' (" << TensorTypeText(needed) << "), which "
                                   << NodeLabel(producer) << " output " << out_tag << " does not send (it sends "
                                   << Names(sent) << ")");
      continue;
    }
    const std::string why = Disagreement(*found, needed);
    if (!why.empty()) {
      problems->push_back(StrCat() << "stream '" << stream << "': tensor '" << needed.name << "' is "
                                   << TensorTypeText(*found) << " from " << NodeLabel(producer) << " output " << out_tag
                                   << ", but " << NodeLabel(node) << " input " << in_tag << " needs "
                                   << TensorTypeText(needed) << ": " << why);
      continue;
    }
    // A free symbol of this node takes the size the producer knows, once per node.
    for (size_t d = 0; d < needed.dims.size(); ++d) {
      const TensorDim& dim = needed.dims[d];
      if (dim.size > 0 || dim.symbol.empty() || found->dims[d].size <= 0) continue;
      const std::string where = StrCat() << "'" << needed.name << "' on input " << in_tag;
      auto [it, fresh] = arrived->sizes.emplace(dim.symbol, std::make_pair(found->dims[d].size, where));
      if (fresh || it->second.first == found->dims[d].size) continue;
      problems->push_back(StrCat() << NodeLabel(node) << ": " << dim.symbol << " is " << it->second.first << " in "
                                   << it->second.second << " but " << found->dims[d].size << " in " << where
                                   << " (from " << NodeLabel(producer) << ")");
    }
  }
}

// An output's free symbols sized as they arrived on the node's inputs.
void BindArrived(const ArrivedSizes& arrived, PortTensors* port) {
  for (TensorType& t : port->tensors) {
    for (TensorDim& d : t.dims) {
      if (d.size > 0) continue;
      if (auto it = arrived.sizes.find(d.symbol); it != arrived.sizes.end()) d.size = it->second.first;
    }
  }
}

}  // namespace

StatusOr<std::vector<PortTensors>> ResolveInputTypes(const std::string& node_type, const NodeContract& contract,
                                                     const google::protobuf::Message* options) {
  const ContractBinding binding = contract.Bind(options);
  std::vector<PortTensors> types;
  for (const PortSpec& port : contract.inputs()) {
    TBP_ASSIGN_OR_RETURN(PortTensors t, BoundPort(node_type, contract, port, binding, /*input=*/true));
    types.push_back(std::move(t));
  }
  return types;
}

void ResolveAndCheckTensorTypes(ValidatedGraph* graph, std::vector<std::string>* problems) {
  for (BuiltNode& node : graph->nodes) {  // topological: a producer's outputs are resolved first
    const ContractBinding binding = node.contract.Bind(node.options.get());
    node.input_types.assign(node.contract.inputs().size(), PortTensors{});
    node.output_types.assign(node.contract.outputs().size(), PortTensors{});
    bool typed = true;
    ArrivedSizes arrived;
    for (size_t p = 0; p < node.contract.inputs().size(); ++p) {
      StatusOr<PortTensors> t = BoundPort(node.type, node.contract, node.contract.inputs()[p], binding, true);
      if (!t.ok()) {
        problems->push_back(StrCat() << "node '" << node.name << "': " << t.status().message());
        typed = false;
        continue;
      }
      node.input_types[p] = std::move(t).value();
      CheckInput(*graph, node, static_cast<int>(p), &arrived, problems);
    }
    for (size_t p = 0; typed && p < node.contract.outputs().size(); ++p) {
      const PortSpec& port = node.contract.outputs()[p];
      StatusOr<PortTensors> declared = BoundPort(node.type, node.contract, port, binding, false);
      if (declared.ok()) BindArrived(arrived, &declared.value());
      StatusOr<PortTensors> out =
          declared.ok() ? ResolvedOutput(*graph, node, port, std::move(declared).value()) : declared.status();
      if (!out.ok()) {
        problems->push_back(StrCat() << "node '" << node.name << "': " << out.status().message());
        continue;
      }
      node.output_types[p] = std::move(out).value();
    }
  }
}

}  // namespace tbp
