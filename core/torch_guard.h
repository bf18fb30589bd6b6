// What every node body runs inside: thread-local LibTorch settings and exception
// conversion (docs/engine.md).
//
// c10::InferenceMode and OpenMP's thread count are per thread, and TBB runs bodies on
// whatever worker is free, so the scope is entered inside each task body, never in main.
#pragma once

#include <ATen/core/Tensor.h>

#include <functional>
#include <memory>
#include <string>

#include "core/status.h"

namespace tbp {
namespace compat {
class CudaBf16Autocast;
}

// LibTorch's CUDA autocast in bfloat16 on the calling thread while alive, when `enabled`
// (executor.precision BF16 on a GPU); nothing otherwise. For code that runs a model outside
// RunGuarded (the trainer), without the LibTorch version differences (core/torch_compat.h).
class Bf16AutocastScope {
 public:
  explicit Bf16AutocastScope(bool enabled);
  ~Bf16AutocastScope();
  Bf16AutocastScope(const Bf16AutocastScope&) = delete;
  Bf16AutocastScope& operator=(const Bf16AutocastScope&) = delete;

 private:
  std::unique_ptr<compat::CudaBf16Autocast> autocast_;
};

// What leaves an autocast region is float32 again (executor.precision BF16: the edges, the
// losses and the files keep the graph's compute dtype): a bfloat16 or float16 tensor, which
// autocast makes, as float32; any other tensor as it is.
bool IsReducedFloat(const at::Tensor& t);
at::Tensor Float32IfReduced(const at::Tensor& t);

// Sets the calling thread's LibTorch intra-op thread count (no-op when already equal).
void SetIntraOpThreads(int threads);

// Runs `fn` with InferenceMode set as asked, `intra_op_threads` LibTorch threads on this thread
// and, with `cuda_bf16_autocast`, CUDA autocast in bfloat16 (executor.precision BF16 on a GPU);
// anything thrown (c10::Error, CUDA's out of memory among them, cv::Exception, std::exception,
// other) becomes an INTERNAL status whose message starts with `what` (e.g. "node 'bev' Process").
Status RunGuarded(const std::string& what, bool inference_mode, int intra_op_threads, const std::function<Status()>& fn,
                  bool cuda_bf16_autocast = false);

}  // namespace tbp
