// SwinBlockInference: one Swin block's forward (swin.h) for eval mode without autograd, as one
// pass over the map instead of a dozen.
//
//   Same function as SwinBlockImpl::forward in eval mode (no stochastic depth): outputs equal
//   the module's to float rounding (tests/temporal_stpt/swin_inference_test.cc).
//   How: windows are independent (every token belongs to exactly one window of the block's
//   geometry, padding and shift included), and everything else in a block is per token. So the
//   block runs over chunks of windows: gather the chunk's tokens through the geometry's index
//   map (pad, roll and partition in one step), LayerNorm, the attention linears (oneDNN, the
//   residual adds fused), attention inside each window (vector_kernels.h), the MLP (GELU fused
//   into the first linear), and scatter the real tokens back. A decoder chunk covers the same
//   windows of all R query maps that read one memory map, so the memory's keys and values are
//   computed once per window, not once per query map. Chunks are shared dynamically among the
//   LibTorch intra-op threads; each chunk's buffers stay in cache.
//   Weights are the module's current ones (nothing packed). Window geometry as the module's.
//   Sizes: window <= 8 (64 tokens) and head width <= 256, float32 CPU tensors (maps, mask and
//   weights; other devices throw c10::Error); otherwise the module's forward is used.
#pragma once

#include <torch/torch.h>

#include "plugins/temporal_stpt/swin.h"

namespace tbp::plugins::stpt {

// Whether SwinBlockInference supports this block's sizes.
bool SwinBlockInferenceSupports(const SwinBlockImpl& block);

// x [B, H, W, C]; memory [Bk, H, W, C] for a decoder block (B a multiple of Bk, query map
// b * R + r reads memory map b), undefined otherwise -> [B, H, W, C].
torch::Tensor SwinBlockInference(const SwinBlockImpl& block, const torch::Tensor& x, const WindowGeometry& geometry,
                                 const torch::Tensor& memory);

}  // namespace tbp::plugins::stpt
