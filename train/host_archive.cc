// Module and optimizer archives as host tensors (train/host_archive.h).
#include "train/host_archive.h"

#include <utility>
#include <vector>

#include "core/device_transfer.h"

namespace tbp::train {
namespace {

bool EveryTensorOnHost(const torch::nn::Module& module) {
  for (const torch::Tensor& p : module.parameters()) {
    if (!p.is_cpu()) return false;
  }
  for (const torch::Tensor& b : module.buffers()) {
    if (!b.is_cpu()) return false;
  }
  return true;
}

// A host copy that reads in the archive as the tensor itself would: a parameter stays a leaf
// with its requires_grad, not a node of the copy's graph.
torch::Tensor HostCopy(const torch::Tensor& t) {
  if (!t.defined()) return t;
  torch::NoGradGuard no_grad;
  return ToHost(t).detach().requires_grad_(t.requires_grad());
}

// The optimizer's per-parameter state, for a moment on the host: swapped in, then back.
class StateOnHost {
 public:
  explicit StateOnHost(torch::optim::AdamW& optimizer) {
    for (auto& [key, state] : optimizer.state()) {
      auto& s = static_cast<torch::optim::AdamWParamState&>(*state);
      if (Host(s.exp_avg()) && Host(s.exp_avg_sq()) && Host(s.max_exp_avg_sq())) continue;
      saved_.push_back({&s, {s.exp_avg(), s.exp_avg_sq(), s.max_exp_avg_sq()}});
      s.exp_avg(HostCopy(s.exp_avg())).exp_avg_sq(HostCopy(s.exp_avg_sq()));
      s.max_exp_avg_sq(HostCopy(s.max_exp_avg_sq()));
    }
  }
  ~StateOnHost() {
    for (auto& [s, tensors] : saved_) s->exp_avg(tensors[0]).exp_avg_sq(tensors[1]).max_exp_avg_sq(tensors[2]);
  }
  StateOnHost(const StateOnHost&) = delete;
  StateOnHost& operator=(const StateOnHost&) = delete;

 private:
  static bool Host(const torch::Tensor& t) { return !t.defined() || t.is_cpu(); }
  std::vector<std::pair<torch::optim::AdamWParamState*, std::vector<torch::Tensor>>> saved_;
};

}  // namespace

void WriteModuleAsHostCopies(const torch::nn::Module& module, torch::serialize::OutputArchive& archive) {
  for (const auto& p : module.named_parameters(/*recurse=*/false)) archive.write(p.key(), HostCopy(p.value()));
  for (const auto& b : module.named_buffers(/*recurse=*/false))
    archive.write(b.key(), HostCopy(b.value()), /*is_buffer=*/true);
  for (const auto& child : module.named_children()) {
    if (!child.value()->is_serializable()) continue;
    torch::serialize::OutputArchive child_archive(archive.compilation_unit());
    WriteModuleAsHostCopies(*child.value(), child_archive);
    archive.write(child.key(), child_archive);
  }
}

void SaveModuleOnHost(const torch::nn::Module& module, torch::serialize::OutputArchive& archive) {
  if (EveryTensorOnHost(module)) {
    module.save(archive);
    return;
  }
  WriteModuleAsHostCopies(module, archive);
}

void SaveOptimizerOnHost(torch::optim::AdamW& optimizer, torch::serialize::OutputArchive& archive) {
  const StateOnHost on_host(optimizer);
  optimizer.save(archive);
}

void LoadArchiveOnto(torch::serialize::InputArchive& archive, const char* data, size_t size, c10::Device device) {
  if (device.is_cpu()) {
    archive.load_from(data, size);
  } else {
    archive.load_from(data, size, device);
  }
}

}  // namespace tbp::train
