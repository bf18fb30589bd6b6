// Input checks shared by the head nodes: a named float32 tensor of an expected shape, or an
// error that names the port, the tensor, the expected and the actual shape.
#pragma once

#include <ATen/ATen.h>

#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "core/packet.h"
#include "core/status.h"

namespace tbp::stages {

// One expected dimension: a fixed size (> 0) or any size (-1), with its name for messages.
struct Dim {
  const char* name;
  int64_t size = -1;
};

// "[T+1, 256, X, Y]": fixed sizes as numbers, free ones by name.
inline std::string DimsText(const std::vector<Dim>& dims) {
  std::ostringstream os;
  os << "[";
  for (size_t i = 0; i < dims.size(); ++i) {
    if (i) os << ", ";
    if (dims[i].size > 0) {
      os << dims[i].size;
    } else {
      os << dims[i].name;
    }
  }
  os << "]";
  return os.str();
}

// The tensor `name` of `packet` (input port `port`), checked to be float32 with `dims`.
inline StatusOr<at::Tensor> CheckedTensor(const Packet& packet, const std::string& port,
                                          const std::string& name, const std::vector<Dim>& dims) {
  StatusOr<at::Tensor> found = packet.Get(name);
  if (!found.ok()) {
    return Status(found.status().code(),
                  StrCat() << "input " << port << ": " << found.status().message());
  }
  at::Tensor t = *found;
  TBP_RET_CHECK(t.defined(), "input " << port << ": tensor '" << name << "' is undefined");
  bool ok = t.scalar_type() == at::kFloat && t.dim() == static_cast<int64_t>(dims.size());
  for (size_t i = 0; ok && i < dims.size(); ++i) {
    ok = dims[i].size < 0 ? t.size(i) > 0 : t.size(i) == dims[i].size;
  }
  TBP_RET_CHECK(ok, "input " << port << ": tensor '" << name << "' must be float32 " << DimsText(dims)
                             << ", got " << t.scalar_type() << " " << t.sizes());
  return t;
}

}  // namespace tbp::stages
