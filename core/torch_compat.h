// The places where the two LibTorch versions tbp builds against differ, written once: Debian's
// 1.13.1 (the default build) and PyPI's 2.11.0 (the CUDA configuration, docs/gpu.md). Code
// that would otherwise need an #if on TORCH_VERSION uses these names instead, so both builds
// compile the same lines. Every unit that includes this header is in the CUDA compile check
// (scripts/cuda_units.py), so a branch only 2.11 reads is compiled by CI.
#pragma once

#include <ATen/autocast_mode.h>
#include <c10/core/Allocator.h>
#include <torch/version.h>

#include <cstddef>

namespace tbp::compat {

inline constexpr bool kTorch2 = TORCH_VERSION_MAJOR >= 2;

// c10::Allocator: 1.13's allocate() is const; 2.x's is not and adds a pure copy_data(). A tbp
// allocator derives from this and implements AllocateBytes; the copy is a plain memcpy.
class Allocator : public c10::Allocator {
 public:
  virtual c10::DataPtr AllocateBytes(size_t n) const = 0;

#if TORCH_VERSION_MAJOR >= 2
  c10::DataPtr allocate(size_t n) final { return AllocateBytes(n); }
  void copy_data(void* dest, const void* src, std::size_t count) const final { default_copy_data(dest, src, count); }
#else
  c10::DataPtr allocate(size_t n) const final { return AllocateBytes(n); }
#endif
};

// LibTorch's CUDA autocast in bfloat16 on the calling thread while alive, entered and left as
// Python's torch.autocast("cuda", torch.bfloat16) does (the weight-cast cache is cleared when
// the outermost one ends). 1.13 names the CUDA switches set_enabled/set_autocast_gpu_dtype; 2.x
// takes the device type. Autocast is per thread: make one inside each task body.
class CudaBf16Autocast {
 public:
  CudaBf16Autocast() {
#if TORCH_VERSION_MAJOR >= 2
    was_enabled_ = at::autocast::is_autocast_enabled(at::kCUDA);
    was_dtype_ = at::autocast::get_autocast_dtype(at::kCUDA);
    at::autocast::set_autocast_enabled(at::kCUDA, true);
    at::autocast::set_autocast_dtype(at::kCUDA, at::kBFloat16);
#else
    was_enabled_ = at::autocast::is_enabled();
    was_dtype_ = at::autocast::get_autocast_gpu_dtype();
    at::autocast::set_enabled(true);
    at::autocast::set_autocast_gpu_dtype(at::kBFloat16);
#endif
    at::autocast::increment_nesting();
  }
  ~CudaBf16Autocast() {
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
#if TORCH_VERSION_MAJOR >= 2
    at::autocast::set_autocast_enabled(at::kCUDA, was_enabled_);
    at::autocast::set_autocast_dtype(at::kCUDA, was_dtype_);
#else
    at::autocast::set_enabled(was_enabled_);
    at::autocast::set_autocast_gpu_dtype(was_dtype_);
#endif
  }
  CudaBf16Autocast(const CudaBf16Autocast&) = delete;
  CudaBf16Autocast& operator=(const CudaBf16Autocast&) = delete;

 private:
  bool was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kHalf;
};

}  // namespace tbp::compat
