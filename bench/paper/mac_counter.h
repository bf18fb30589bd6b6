// Counts the multiply-accumulates of the ATen operators run while a MacCounter is alive, from
// their input shapes, as PyTorch's profiler counts FLOPs: convolutions (forward and transposed,
// counted once at aten::convolution), mm, addmm, bmm and baddbmm (what linear and matmul
// decompose into). Element-wise work, norms, softmax and sampling are not counted, and neither
// is anything that bypasses ATen (the fused inference paths call oneDNN directly): count a
// module's reference path.
#pragma once

#include <cstdint>

namespace tbp::bench {

class MacCounter {
 public:
  MacCounter();  // one counter alive at a time
  ~MacCounter();
  MacCounter(const MacCounter&) = delete;
  MacCounter& operator=(const MacCounter&) = delete;
  int64_t macs() const;

 private:
  uint64_t handle_;
};

}  // namespace tbp::bench
