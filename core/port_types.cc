#include "core/port_types.h"

#include <algorithm>
#include <cctype>
#include <set>

namespace tbp {
namespace {

const std::set<std::string>& KnownDtypes() {
  static const std::set<std::string> names = {"float32", "float64", "float16",     "bfloat16",
                                              "uint8",   "int8",    "int16",       "int32",
                                              "int64",   "bool",    kComputeDtype, kAnyTensorDtype};
  return names;
}

std::string Trim(const std::string& s) {
  const size_t begin = s.find_first_not_of(" \t\n");
  if (begin == std::string::npos) return "";
  return s.substr(begin, s.find_last_not_of(" \t\n") - begin + 1);
}

std::vector<std::string> Split(const std::string& s, char separator) {
  std::vector<std::string> parts;
  size_t start = 0;
  while (true) {
    const size_t at = s.find(separator, start);
    parts.push_back(Trim(s.substr(start, at == std::string::npos ? std::string::npos : at - start)));
    if (at == std::string::npos) return parts;
    start = at + 1;
  }
}

bool IsSymbol(const std::string& s) {
  return !s.empty() && std::isalpha(static_cast<unsigned char>(s[0])) &&
         std::all_of(s.begin(), s.end(),
                     [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '+' || c == '\''; });
}

// "[T+1, C, 4]" -> dims; the text between the brackets may be empty (a 0-d tensor).
StatusOr<std::vector<TensorDim>> ParseDims(const std::string& text, const std::string& item) {
  std::vector<TensorDim> dims;
  if (Trim(text).empty()) return dims;
  for (const std::string& d : Split(text, ',')) {
    TensorDim dim;
    if (!d.empty() && std::all_of(d.begin(), d.end(), [](unsigned char c) { return std::isdigit(c); })) {
      dim.size = std::stoll(d);
      TBP_RET_CHECK(dim.size > 0, "tensor type '" << item << "': a fixed size must be positive, got " << d);
    } else {
      TBP_RET_CHECK(IsSymbol(d), "tensor type '" << item << "': dim '" << d << "' is neither a number nor a symbol");
      dim.symbol = d;
    }
    dims.push_back(dim);
  }
  return dims;
}

// The text between '[' and the matching ']' of `s`, which must end there.
StatusOr<std::string> Bracketed(const std::string& s, size_t open, const std::string& item) {
  const size_t close = s.find(']', open);
  TBP_RET_CHECK(open != std::string::npos && close != std::string::npos,
                "tensor type '" << item << "' needs its dims in brackets, e.g. 'bev: compute[C, X, Y]'");
  return s.substr(open + 1, close - open - 1);
}

Status ParseItem(const std::string& item, PortTensors* port) {
  if (const size_t dots = item.find("..."); dots != std::string::npos) {
    TBP_RET_CHECK(port->passes.empty(), "port type passes two ports on ('" << item << "')");
    if (dots > 0) {
      TBP_RET_CHECK(item[0] == '[' && item[dots - 1] == ']',
                    "'" << item << "': the axes put in front of passed tensors go in brackets, e.g. '[F]...PARTS'");
      TBP_ASSIGN_OR_RETURN(std::string prefix, Bracketed(item, 0, item));
      TBP_ASSIGN_OR_RETURN(port->passes_prefix, ParseDims(prefix, item));
    }
    std::string passed = Trim(item.substr(dots + 3));
    if (const size_t without = passed.find(" without "); without != std::string::npos) {
      for (const std::string& name : Split(passed.substr(without + 9), ',')) {
        TBP_RET_CHECK(!name.empty(), "'" << item << "' has an empty name after 'without'");
        port->passes_without.push_back(name);
      }
      passed = Trim(passed.substr(0, without));
    }
    port->passes = passed;
    TBP_RET_CHECK(!port->passes.empty(), "'" << item << "' names no input port after '...'");
    return OkStatus();
  }
  const size_t colon = item.find(':');
  TBP_RET_CHECK(colon != std::string::npos, "tensor type '" << item << "' needs 'name: dtype[dims]'");
  TensorType type;
  type.name = Trim(item.substr(0, colon));
  if (!type.name.empty() && type.name.back() == '?') {
    type.optional = true;
    type.name = Trim(type.name.substr(0, type.name.size() - 1));
  }
  TBP_RET_CHECK(!type.name.empty(), "tensor type '" << item << "' has no name");
  const std::string rest = Trim(item.substr(colon + 1));
  const size_t open = rest.find('[');
  type.dtype = Trim(rest.substr(0, open));
  TBP_RET_CHECK(KnownDtypes().count(type.dtype) > 0,
                "tensor type '" << item << "': unknown dtype '" << type.dtype << "'");
  TBP_ASSIGN_OR_RETURN(std::string dims, Bracketed(rest, open, item));
  TBP_RET_CHECK(rest.back() == ']', "tensor type '" << item << "' has text after its dims");
  TBP_ASSIGN_OR_RETURN(type.dims, ParseDims(dims, item));
  TBP_RET_CHECK(port->Find(type.name) == nullptr, "tensor '" << type.name << "' declared twice on one port");
  port->tensors.push_back(std::move(type));
  return OkStatus();
}

std::string DimsText(const std::vector<TensorDim>& dims) {
  std::string s = "[";
  for (size_t i = 0; i < dims.size(); ++i) {
    if (i) s += ", ";
    s += dims[i].size > 0 ? std::to_string(dims[i].size) : dims[i].symbol;
  }
  return s + "]";
}

}  // namespace

const TensorType* PortTensors::Find(const std::string& name) const {
  for (const TensorType& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

StatusOr<PortTensors> ParsePortTensors(const std::string& text) {
  PortTensors port;
  if (Trim(text).empty()) return port;  // a generic port
  for (const std::string& item : Split(text, ';')) {
    TBP_RET_CHECK(!item.empty(), "port type '" << text << "' has an empty item");
    TBP_RETURN_IF_ERROR(ParseItem(item, &port));
  }
  port.complete = port.passes.empty();  // with a pass, complete once the passed port is
  return port;
}

StatusOr<PortTensors> BindPortTensors(const std::string& text, const ContractBinding& binding) {
  TBP_ASSIGN_OR_RETURN(PortTensors port, ParsePortTensors(text));
  auto bind = [&](std::vector<TensorDim>& dims) {
    for (TensorDim& d : dims) {
      if (d.size > 0) continue;
      if (auto it = binding.dims.find(d.symbol); it != binding.dims.end() && it->second > 0) d.size = it->second;
    }
  };
  for (TensorType& t : port.tensors) bind(t.dims);
  bind(port.passes_prefix);
  return port;
}

std::string ResolvedDtype(const std::string& dtype, const std::string& compute_dtype) {
  return dtype == kComputeDtype ? compute_dtype : dtype;
}

std::string TensorTypeText(const TensorType& type) { return type.dtype + DimsText(type.dims); }

std::string PortTensorsText(const PortTensors& port) {
  std::string s;
  for (const TensorType& t : port.tensors) {
    s += (s.empty() ? "" : "; ") + t.name + (t.optional ? "?" : "") + ": " + TensorTypeText(t);
  }
  if (!port.passes.empty()) {
    s += (s.empty() ? "" : "; ") + (port.passes_prefix.empty() ? "" : DimsText(port.passes_prefix)) + "..." +
         port.passes;
    for (size_t i = 0; i < port.passes_without.size(); ++i) s += (i ? ", " : " without ") + port.passes_without[i];
  }
  if (!port.complete && port.passes.empty()) s += s.empty() ? "any tensors" : "; ...";
  return s;
}

}  // namespace tbp
