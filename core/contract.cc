#include "core/contract.h"

namespace tbp {
namespace {

int IndexOf(const std::vector<PortSpec>& ports, const std::string& tag) {
  for (size_t i = 0; i < ports.size(); ++i) {
    if (ports[i].tag == tag) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace

int NodeContract::InputIndex(const std::string& tag) const { return IndexOf(inputs_, tag); }
int NodeContract::OutputIndex(const std::string& tag) const { return IndexOf(outputs_, tag); }

std::string NodeContract::ConcurrencyText() const {
  if (max_concurrency_ == kUnlimited) return "unlimited";
  if (max_concurrency_ == kSerial) return ordered_ ? "serial, ordered" : "serial";
  return "at most " + std::to_string(max_concurrency_);
}

}  // namespace tbp
