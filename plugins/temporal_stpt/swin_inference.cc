#include "plugins/temporal_stpt/swin_inference.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "model/kernels/module_kernels.h"
#include "model/kernels/vector_kernels.h"

namespace tbp::plugins::stpt {
namespace {

using kernels::Activation;
using kernels::DenseWeights;
using kernels::LayerNormWeights;

// Rows (tokens of all query maps) a chunk aims at, as floats of one [rows, C] buffer (1 MB): a
// chunk's buffers (about six such plus the MLP's 4x wider hidden layer, some 10 MB) stay in L3
// and each step's working set in L2.
constexpr int64_t kChunkFloats = int64_t{1} << 18;

// Flat source index (row * W + col) of every token of every window, or -1 for padding: the
// module's pad, roll by (-shift_h, -shift_w) and window partition as one lookup. The inverse
// (window reverse, roll back, crop) writes each real token back through the same table.
std::vector<int64_t> WindowTokenSources(const WindowGeometry& g) {
  const int64_t ws = g.ws, n = ws * ws, windows_per_row = g.Wp / ws;
  std::vector<int64_t> sources(g.num_windows * n);
  for (int64_t w = 0; w < g.num_windows; ++w) {
    for (int64_t t = 0; t < n; ++t) {
      const int64_t r = ((w / windows_per_row) * ws + t / ws + g.shift_h) % g.Hp;
      const int64_t c = ((w % windows_per_row) * ws + t % ws + g.shift_w) % g.Wp;
      sources[w * n + t] = (r < g.H && c < g.W) ? r * g.W + c : -1;
    }
  }
  return sources;
}

// One WindowAttentionImpl's parameters.
struct AttentionWeights {
  std::unique_ptr<DenseWeights> qkv, q, kv;
  DenseWeights proj;
  at::Tensor bias;  // [heads, N, N]
  int64_t heads, head_dim;
  float scale;

  explicit AttentionWeights(const WindowAttentionImpl& a)
      : proj(*a.proj),
        bias(a.RelativeBias().contiguous()),
        heads(a.heads()),
        head_dim(a.dim() / a.heads()),
        scale(static_cast<float>(std::pow(static_cast<double>(a.dim() / a.heads()), -0.5))) {
    if (a.cross()) {
      q = std::make_unique<DenseWeights>(*a.q);
      kv = std::make_unique<DenseWeights>(*a.kv);
    } else {
      qkv = std::make_unique<DenseWeights>(*a.qkv);
    }
  }

  // Every head of every window in [0, windows) of one query map: q rows q_stride apart (head h
  // at column h * head_dim), keys at k + ..., values at v + ... (kv_stride apart), output rows
  // of `dim` floats. allowed: the first window's [N, N] mask, or null.
  void Attend(const float* q_rows, int64_t q_stride, const float* k_rows, const float* v_rows, int64_t kv_stride,
              int64_t windows, int64_t n, const uint8_t* allowed, float* out, int64_t dim) const {
    const float* b = bias.data_ptr<float>();
    for (int64_t w = 0; w < windows; ++w) {
      const int64_t row = w * n;
      const uint8_t* mask = allowed != nullptr ? allowed + w * n * n : nullptr;
      for (int64_t h = 0; h < heads; ++h) {
        const int64_t col = h * head_dim;
        kernels::WindowAttentionHead(q_rows + row * q_stride + col, q_stride, k_rows + row * kv_stride + col,
                                     v_rows + row * kv_stride + col, kv_stride, n, head_dim, scale, b + h * n * n, mask,
                                     out + row * dim + col, dim);
      }
    }
  }
};

struct BlockWeights {
  LayerNormWeights norm1;
  AttentionWeights self;
  std::unique_ptr<LayerNormWeights> norm_cross, norm_memory;  // decoder only
  std::unique_ptr<AttentionWeights> cross;
  LayerNormWeights norm_mlp;  // norm3 in a decoder block, norm2 in an encoder block
  DenseWeights fc1, fc2;

  explicit BlockWeights(const SwinBlockImpl& b)
      : norm1(*b.norm1),
        self(*b.attn),
        norm_mlp(b.options().cross_attention ? *b.norm3 : *b.norm2),
        fc1(*b.mlp->ptr<torch::nn::LinearImpl>(0)),
        fc2(*b.mlp->ptr<torch::nn::LinearImpl>(2)) {
    if (b.options().cross_attention) {
      norm_cross = std::make_unique<LayerNormWeights>(*b.norm2);
      norm_memory = std::make_unique<LayerNormWeights>(*b.norm_memory);
      cross = std::make_unique<AttentionWeights>(*b.cross_attn);
    }
  }
};

// One worker's buffers, carved from one LibTorch allocation: the caching CPU allocator
// (core/caching_cpu_allocator.h) hands the same block back call after call, where std::vector's
// would be a fresh mmap to page-fault in every time.
struct Scratch {
  at::Tensor storage;
  float *x, *xn, *qkv, *attended, *hidden, *memory, *kv;
  Scratch(int64_t rows, int64_t tokens, int64_t dim, int64_t hidden_dim) {
    const int64_t sizes[] = {rows * dim,        rows * dim,   rows * 3 * dim,  rows * dim,
                             rows * hidden_dim, tokens * dim, tokens * 2 * dim};
    int64_t total = 0;
    for (int64_t n : sizes) total += n;
    storage = at::empty({total}, at::kFloat);  // host: the CPU kernels' scratch
    float* at = storage.data_ptr<float>();
    float** parts[] = {&x, &xn, &qkv, &attended, &hidden, &memory, &kv};
    for (int i = 0; i < 7; ++i) {
      *parts[i] = at;
      at += sizes[i];
    }
  }
};

// What every chunk of one call shares: the block's weights, the geometry's lookups, the chunk
// layout and the input, memory and output maps.
struct BlockPass {
  const BlockWeights& w;
  int64_t dim, hidden, n, map;  // channels, MLP width, tokens per window, tokens per map
  int64_t per_map;              // query maps reading one memory map (R)
  int64_t num_windows, windows_per_chunk, chunks_per_map;
  const int64_t* sources;  // WindowTokenSources
  const uint8_t* allowed;  // the geometry's mask, or null
  const float* xp;         // [B, H, W, C]
  const float* mp;         // [Bk, H, W, C], or null
  float* yp;               // [B, H, W, C]
};

// One work item: windows [w0, w0 + windows) of the R query maps that read memory map bk.
struct ChunkView {
  int64_t bk, windows, tokens, rows;
  const int64_t* src;   // the chunk's token sources
  const uint8_t* mask;  // the chunk's first window's mask, or null
};

ChunkView ChunkOf(const BlockPass& p, int64_t item) {
  ChunkView c;
  c.bk = item / p.chunks_per_map;
  const int64_t w0 = (item % p.chunks_per_map) * p.windows_per_chunk;
  c.windows = std::min(p.windows_per_chunk, p.num_windows - w0);
  c.tokens = c.windows * p.n;
  c.rows = p.per_map * c.tokens;
  c.src = p.sources + w0 * p.n;
  c.mask = p.allowed != nullptr ? p.allowed + w0 * p.n * p.n : nullptr;
  return c;
}

// Map m's tokens of the chunk into rows of `out`, zeros for padding.
void GatherTokens(const BlockPass& p, const ChunkView& c, const float* maps_base, int64_t m, float* out) {
  const int64_t dim = p.dim;
  const float* base = maps_base + m * p.map * dim;
  for (int64_t t = 0; t < c.tokens; ++t) {
    float* row = out + t * dim;
    if (c.src[t] >= 0) {
      std::memcpy(row, base + c.src[t] * dim, dim * sizeof(float));
    } else {
      std::fill(row, row + dim, 0.0f);
    }
  }
}

// x += W-MSA(LN1 x)
void SelfAttentionStep(const BlockPass& p, const ChunkView& c, Scratch& s) {
  const int64_t dim = p.dim;
  std::memcpy(s.xn, s.x, c.rows * dim * sizeof(float));
  p.w.norm1.Apply(s.xn, c.rows);
  p.w.self.qkv->Apply(s.xn, c.rows, dim, s.qkv, 3 * dim);
  for (int64_t r = 0; r < p.per_map; ++r) {
    const float* qkv = s.qkv + r * c.tokens * 3 * dim;
    p.w.self.Attend(qkv, 3 * dim, qkv + dim, qkv + 2 * dim, 3 * dim, c.windows, p.n, c.mask,
                    s.attended + r * c.tokens * dim, dim);
  }
  p.w.self.proj.Apply(s.attended, c.rows, dim, s.x, dim, Activation::kNone, /*accumulate=*/true);
}

// x += W-CA(LN2 x, LN_m memory): the memory's keys and values once for all R query maps.
void CrossAttentionStep(const BlockPass& p, const ChunkView& c, Scratch& s) {
  const int64_t dim = p.dim;
  const AttentionWeights& cross = *p.w.cross;
  GatherTokens(p, c, p.mp, c.bk, s.memory);
  p.w.norm_memory->Apply(s.memory, c.tokens);
  cross.kv->Apply(s.memory, c.tokens, dim, s.kv, 2 * dim);
  std::memcpy(s.xn, s.x, c.rows * dim * sizeof(float));
  p.w.norm_cross->Apply(s.xn, c.rows);
  cross.q->Apply(s.xn, c.rows, dim, s.qkv, dim);
  for (int64_t r = 0; r < p.per_map; ++r) {
    cross.Attend(s.qkv + r * c.tokens * dim, dim, s.kv, s.kv + dim, 2 * dim, c.windows, p.n, c.mask,
                 s.attended + r * c.tokens * dim, dim);
  }
  cross.proj.Apply(s.attended, c.rows, dim, s.x, dim, Activation::kNone, /*accumulate=*/true);
}

// x += MLP(LN x)
void MlpStep(const BlockPass& p, const ChunkView& c, Scratch& s) {
  std::memcpy(s.xn, s.x, c.rows * p.dim * sizeof(float));
  p.w.norm_mlp.Apply(s.xn, c.rows);
  p.w.fc1.Apply(s.xn, c.rows, p.dim, s.hidden, p.hidden, Activation::kGeluErf);
  p.w.fc2.Apply(s.hidden, c.rows, p.hidden, s.x, p.dim, Activation::kNone, /*accumulate=*/true);
}

// The real tokens of every query map of the chunk back to their places in the output.
void ScatterTokens(const BlockPass& p, const ChunkView& c, const Scratch& s) {
  const int64_t dim = p.dim;
  for (int64_t r = 0; r < p.per_map; ++r) {
    float* base = p.yp + (c.bk * p.per_map + r) * p.map * dim;
    const float* rows_r = s.x + r * c.tokens * dim;
    for (int64_t t = 0; t < c.tokens; ++t) {
      if (c.src[t] >= 0) std::memcpy(base + c.src[t] * dim, rows_r + t * dim, dim * sizeof(float));
    }
  }
}

void RunChunk(const BlockPass& p, int64_t item, Scratch& s) {
  const ChunkView c = ChunkOf(p, item);
  for (int64_t r = 0; r < p.per_map; ++r) GatherTokens(p, c, p.xp, c.bk * p.per_map + r, s.x + r * c.tokens * p.dim);
  SelfAttentionStep(p, c, s);
  if (p.w.cross) CrossAttentionStep(p, c, s);
  MlpStep(p, c, s);
  ScatterTokens(p, c, s);
}

// The checks that come before anything is read (the memory's shape is checked once it is known
// to be needed).
void CheckBlockInputs(const SwinBlockImpl& block, const torch::Tensor& x_in, const WindowGeometry& g,
                      const torch::Tensor& memory_in) {
  const SwinBlockOptions& o = block.options();
  TORCH_CHECK(SwinBlockInferenceSupports(block), "SwinBlockInference: window ", o.window, " or head width ",
              o.dim / o.heads, " too large");
  TORCH_CHECK(x_in.dim() == 4 && x_in.size(1) == g.H && x_in.size(2) == g.W && x_in.size(3) == o.dim &&
                  x_in.scalar_type() == at::kFloat,
              "SwinBlockInference: x must be float32 [B, ", g.H, ", ", g.W, ", ", o.dim, "], got ", x_in.scalar_type(),
              " ", x_in.sizes());
  TORCH_CHECK(o.cross_attention == memory_in.defined(),
              "SwinBlockInference: a decoder block needs the encoder "
              "memory and an encoder block takes none");
  TORCH_CHECK(g.ws == o.window, "SwinBlockInference: geometry window ", g.ws, " != the block's window ", o.window);
  TORCH_CHECK(
      !g.allowed.defined() || g.allowed.sizes() == torch::IntArrayRef({g.num_windows, g.ws * g.ws, g.ws * g.ws}),
      "SwinBlockInference: mask must be [", g.num_windows, ", ", g.ws * g.ws, ", ", g.ws * g.ws, "], got ",
      g.allowed.sizes());
  // The loops read host memory; GPU maps take the module's forward (SwinBlockImpl::forward).
  TORCH_CHECK(
      x_in.is_cpu() && (!memory_in.defined() || memory_in.is_cpu()) && (!g.allowed.defined() || g.allowed.is_cpu()),
      "SwinBlockInference: x, memory and the geometry's mask must be CPU tensors; x is on ", x_in.device());
}

}  // namespace

bool SwinBlockInferenceSupports(const SwinBlockImpl& block) {
  const SwinBlockOptions& o = block.options();
  return o.window * o.window <= kernels::kWindowMaxTokens && o.dim / o.heads <= kernels::kWindowMaxHeadDim;
}

torch::Tensor SwinBlockInference(const SwinBlockImpl& block, const torch::Tensor& x_in, const WindowGeometry& g,
                                 const torch::Tensor& memory_in) {
  CheckBlockInputs(block, x_in, g, memory_in);
  if (x_in.size(0) == 0) return torch::empty_like(x_in);
  const torch::Tensor x = x_in.contiguous();
  const torch::Tensor memory = memory_in.defined() ? memory_in.contiguous() : torch::Tensor();
  const int64_t batch = x.size(0), dim = block.options().dim, n = g.ws * g.ws;
  const int64_t maps = memory.defined() ? memory.size(0) : batch;  // key/value maps
  TORCH_CHECK(!memory.defined() || (memory.sizes() == torch::IntArrayRef({maps, g.H, g.W, dim}) && batch % maps == 0),
              "SwinBlockInference: memory must be [Bk, ", g.H, ", ", g.W, ", ", dim, "] with B a multiple of Bk, got ",
              memory.sizes());
  const int64_t per_map = batch / maps;
  const BlockWeights w(block);
  const std::vector<int64_t> sources = WindowTokenSources(g);
  const torch::Tensor allowed_mask = g.allowed.defined() ? g.allowed.to(at::kByte).contiguous() : torch::Tensor();

  const int64_t windows_per_chunk = std::max<int64_t>(1, kChunkFloats / dim / (per_map * n));
  const int64_t chunks_per_map = (g.num_windows + windows_per_chunk - 1) / windows_per_chunk;
  const int64_t workers = std::min<int64_t>(std::max(1, at::get_num_threads()), maps * chunks_per_map);
  std::vector<Scratch> scratch;
  for (int64_t k = 0; k < workers; ++k) {
    scratch.emplace_back(per_map * windows_per_chunk * n, windows_per_chunk * n, dim, w.fc1.out);
  }
  torch::Tensor y = torch::empty_like(x);
  const BlockPass pass{w,
                       dim,
                       w.fc1.out,
                       n,
                       g.H * g.W,
                       per_map,
                       g.num_windows,
                       windows_per_chunk,
                       chunks_per_map,
                       sources.data(),
                       allowed_mask.defined() ? allowed_mask.data_ptr<uint8_t>() : nullptr,
                       x.data_ptr<float>(),
                       memory.defined() ? memory.data_ptr<float>() : nullptr,
                       y.data_ptr<float>()};
  kernels::ForEachItem(maps * chunks_per_map, workers,
                       [&](int64_t item, int64_t worker) { RunChunk(pass, item, scratch[worker]); });
  return y;
}

}  // namespace tbp::plugins::stpt
