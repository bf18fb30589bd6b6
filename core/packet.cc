#include "core/packet.h"

#include <ATen/ATen.h>

namespace tbp {

Packet& Packet::Add(const std::string& name, at::Tensor tensor, const std::string& layout) {
  NamedTensor entry;
  entry.spec.set_name(name);
  if (!layout.empty()) entry.spec.set_layout(layout);
  entry.spec.set_sample_token(meta.sample_token());
  entry.tensor = std::move(tensor);
  return Add(std::move(entry));
}

Packet& Packet::Add(NamedTensor entry) {
  tensors.push_back(std::move(entry));
  return *this;
}

const NamedTensor* Packet::Find(const std::string& name) const {
  for (const auto& t : tensors) {
    if (t.spec.name() == name) return &t;
  }
  return nullptr;
}

StatusOr<at::Tensor> Packet::Get(const std::string& name) const {
  if (const NamedTensor* t = Find(name)) return t->tensor;
  std::string names;
  for (const auto& t : tensors) names += (names.empty() ? "" : ", ") + t.spec.name();
  return NotFoundError(StrCat() << "packet of sample '" << meta.sample_token() << "' has no tensor '" << name
                                << "' (has: " << (names.empty() ? "none" : names) << ")");
}

}  // namespace tbp
