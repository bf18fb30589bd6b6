// Swin Transformer pieces for STPT (docs/model.md): window partition, relative position
// bias, (shifted-)window self- and cross-attention with padding, Swin blocks and stages.
//
//   Layout     Swin code works on channels-last maps [B, H, W, C]; STPT's convs convert.
//   Windows    WindowPartition: [B, H, W, C] (H, W multiples of ws) -> [B*nW, ws*ws, C], windows
//              row-major and batch-major (window id = b*nW + w), tokens row-major inside a window.
//   Geometry   Any H x W works: the map is zero-padded at the bottom/right to Hp x Wp (multiples of
//              ws), rolled by (-s, -s) for shifted windows, partitioned, attended, reversed,
//              rolled back and cropped (the detection repo's order). The mask (WindowGeometry)
//              combines Swin's cyclic-shift region rule with "padded tokens are never keys", so a
//              real token's output does not depend on what the padded positions hold (a small,
//              documented deviation: the detection repo lets padded zeros act as keys).
//              A shift is applied only along an axis with more than one window (Hp > ws); with a
//              single window along an axis the roll would only split that window.
//   Masking    Forbidden logits are REPLACED by -1e9 (masked_fill), not offset by Swin's -100, so
//              forbidden keys get exactly zero weight whatever their content; a real query always
//              sees itself, and an all-padding query row (cropped away) stays finite (uniform).
//   Cross      The cross-attention variant takes queries from one map and keys/values from another
//              map of the same H x W (same windows, same shift, same mask and relative bias). The
//              query batch may be R times the memory batch (b-major: query b*R + r reads memory b),
//              which is how STPT decodes its T'+1 queries against one encoder feature per sample
//              without copying it.
//   Names      Swin's: attn.qkv (self) or attn.q + attn.kv (cross), attn.proj,
//              attn.relative_position_bias_table [(2ws-1)^2, heads], buffer
//              attn.relative_position_index [ws^2, ws^2]; norm1, norm2 (, norm3, norm_memory),
//              mlp.fc1, mlp.fc2.
//   Init       LibTorch defaults, except the bias table: normal(0, .02) truncated at 2 sigma.
//   Dropout    Only stochastic depth (drop_path, per sample, train mode only; identity in eval and
//              for drop_path = 0, the deterministic setting for tests). No attention dropout.
//   Concurrency: forward() is stateless (the geometry is built per call).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

namespace tbp::plugins::stpt {

// [B, H, W, C] -> [B*nW, ws*ws, C]; H and W must be multiples of ws.
torch::Tensor WindowPartition(const torch::Tensor& x, int64_t ws);
// Inverse of WindowPartition: [B*nW, ws*ws, C] -> [B, H, W, C].
torch::Tensor WindowReverse(const torch::Tensor& windows, int64_t ws, int64_t H, int64_t W);

// idx[i, j] = (r_i - r_j + ws - 1) * (2ws - 1) + (c_i - c_j + ws - 1) for the tokens i, j of one
// window (row-major); int64 [ws*ws, ws*ws].
torch::Tensor RelativePositionIndex(int64_t ws);

// Where the windows of an H x W map fall and which token pairs may attend.
struct WindowGeometry {
  int64_t H = 0, W = 0;    // real size
  int64_t Hp = 0, Wp = 0;  // padded to multiples of ws
  int64_t ws = 0;
  int64_t shift_h = 0, shift_w = 0;  // applied roll (0 on an axis with a single window)
  int64_t num_windows = 0;           // per batch element: (Hp/ws) * (Wp/ws)
  // [nW, N, N] bool, true = query i may attend key j; undefined when everything is allowed
  // (no padding, no shift).
  torch::Tensor allowed;
};
// shift: the requested shift (0 or ws/2 in Swin), 0 <= shift < ws. The mask is built on the
// host and handed over on `device` (the maps' device: SwinStage passes its input's).
WindowGeometry MakeWindowGeometry(int64_t H, int64_t W, int64_t ws, int64_t shift, c10::Device device = torch::kCPU);

// Multi-head attention inside windows with a learned relative position bias.
class WindowAttentionImpl : public torch::nn::Module {
 public:
  WindowAttentionImpl(int64_t dim, int64_t heads, int64_t ws, bool cross);
  // xq [Bq*nW, N, C] query windows; xkv [Bk*nW, N, C] key/value windows (ignored for self-
  // attention, where keys and values come from xq), Bq a multiple of Bk; allowed [nW, N, N]
  // bool or undefined (moved to the windows' device when it is elsewhere). Returns [Bq*nW, N, C].
  torch::Tensor forward(const torch::Tensor& xq, const torch::Tensor& xkv, const torch::Tensor& allowed,
                        int64_t num_windows);
  // Bias[h, i, j] = table[idx[i, j], h]: [heads, N, N].
  torch::Tensor RelativeBias() const;

  int64_t dim() const { return dim_; }
  int64_t heads() const { return heads_; }
  int64_t window() const { return ws_; }
  bool cross() const { return cross_; }

  torch::nn::Linear qkv{nullptr};  // self only: dim -> 3 dim
  torch::nn::Linear q{nullptr};    // cross only: dim -> dim
  torch::nn::Linear kv{nullptr};   // cross only: dim -> 2 dim
  torch::nn::Linear proj{nullptr};
  torch::Tensor relative_position_bias_table;  // [(2ws-1)^2, heads]
  torch::Tensor relative_position_index;       // buffer, int64 [N, N]

 private:
  int64_t dim_, heads_, ws_;
  bool cross_;
};
TORCH_MODULE(WindowAttention);

// The whole (shifted-)window attention on maps: pad, roll, partition, attend, reverse, roll back,
// crop. query [Bq, H, W, C]; memory [Bk, H, W, C] for cross-attention (undefined for self).
// pad_value fills the padded positions; it cannot change the real tokens' outputs (the tests
// vary it to show that), so the blocks use 0.
torch::Tensor ShiftedWindowAttention(WindowAttentionImpl& attn, const torch::Tensor& query, const torch::Tensor& memory,
                                     const WindowGeometry& geometry, double pad_value = 0.0);

// Stochastic depth: in training, zeroes the whole residual branch of a sample with probability p
// and scales the kept ones by 1/(1-p); identity otherwise.
torch::Tensor DropPath(const torch::Tensor& x, double p, bool training);

struct SwinBlockOptions {
  int64_t dim = 32;
  int64_t heads = 2;
  int64_t window = 4;
  int64_t shift = 0;  // 0 (W-MSA) or window/2 (SW-MSA)
  double mlp_ratio = 4.0;
  double drop_path = 0.0;
  bool cross_attention = false;  // decoder block: self-attention, then cross-attention to memory
  // Eval mode without autograd runs SwinBlockInference (swin_inference.h), where it supports the
  // sizes; false keeps the module's own forward (the reference).
  bool fused_inference = true;
};

// Pre-norm Swin block. Encoder: x += DP(W-MSA(LN1 x)); x += DP(MLP(LN2 x)).
// Decoder (cross_attention): x += DP(W-MSA(LN1 x)); x += DP(W-CA(LN2 x, LN_m memory));
// x += DP(MLP(LN3 x)). MLP: Linear(dim, mlp_ratio*dim), GELU, Linear(back to dim).
class SwinBlockImpl : public torch::nn::Module {
 public:
  explicit SwinBlockImpl(const SwinBlockOptions& options);
  // x [B, H, W, C]; memory [Bk, H, W, C] (decoder blocks) with B a multiple of Bk. The geometry
  // must be built with this block's shift. In eval mode without autograd, on float32 CPU
  // tensors (inputs, mask and weights), this is SwinBlockInference when
  // options().fused_inference and it supports the block's sizes.
  torch::Tensor forward(const torch::Tensor& x, const WindowGeometry& geometry, const torch::Tensor& memory = {});
  const SwinBlockOptions& options() const { return options_; }
  void set_fused_inference(bool on) { options_.fused_inference = on; }

  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr}, norm_memory{nullptr};
  WindowAttention attn{nullptr}, cross_attn{nullptr};
  torch::nn::Sequential mlp{nullptr};  // fc1, act, fc2

 private:
  SwinBlockOptions options_;
};
TORCH_MODULE(SwinBlock);

// `depth` blocks at one resolution, shifts alternating 0, ws/2 (even block 0), with per-block
// drop_path rates. Builds the two geometries once per call.
class SwinStageImpl : public torch::nn::Module {
 public:
  // block_options.shift and .drop_path are overridden per block.
  SwinStageImpl(const SwinBlockOptions& block_options, int64_t depth, const std::vector<double>& drop_path);
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& memory = {});

  torch::nn::ModuleList blocks{nullptr};
};
TORCH_MODULE(SwinStage);

}  // namespace tbp::plugins::stpt
