// The places where the two LibTorch versions tbp builds against differ, written once: Debian's
// 1.13.1 (the default build) and PyPI's 2.11.0 (the CUDA configuration, docs/gpu.md). Code
// that would otherwise need an #if on TORCH_VERSION uses these names instead, so both builds
// compile the same lines. Every unit that includes this header is in the CUDA compile check
// (scripts/cuda_units.py), so a branch only 2.11 reads is compiled by CI.
#pragma once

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

}  // namespace tbp::compat
