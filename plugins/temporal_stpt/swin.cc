#include "plugins/temporal_stpt/swin.h"

#include "model/kernels/vector_kernels.h"
#include "plugins/temporal_stpt/swin_inference.h"

#include <cmath>

namespace tbp::plugins::stpt {

namespace nn = torch::nn;

namespace {

// Masked logits are replaced by this: exp underflows to exactly 0 in float next to any real
// logit, and an all-masked row stays finite.
constexpr double kMaskedLogit = kernels::kForbiddenLogit;  // as the fused path's kernel

int64_t RoundUp(int64_t v, int64_t m) { return (v + m - 1) / m * m; }

// Swin's 3 regions of the rolled image along one axis of padded length P: windows that do not
// wrap around are region 0; the last window holds region 1 (the rows from the end of the map)
// and region 2 (the rows rolled in from its start).
int64_t Region(int64_t p, int64_t P, int64_t ws, int64_t shift) {
  if (shift == 0 || p < P - ws) return 0;
  return p < P - shift ? 1 : 2;
}

// normal(0, std) truncated at +-2 std by redrawing.
void TruncNormal_(torch::Tensor& t, double std) {
  torch::NoGradGuard no_grad;
  t.normal_(0.0, std);
  for (int i = 0; i < 100; ++i) {
    const torch::Tensor out = t.abs() > 2.0 * std;
    if (!out.any().item<bool>()) break;
    t.copy_(torch::where(out, torch::empty_like(t).normal_(0.0, std), t));
  }
  t.clamp_(-2.0 * std, 2.0 * std);
}

}  // namespace

torch::Tensor WindowPartition(const torch::Tensor& x, int64_t ws) {
  TORCH_CHECK(x.dim() == 4, "WindowPartition: x must be [B, H, W, C], got ", x.sizes());
  const int64_t B = x.size(0), H = x.size(1), W = x.size(2), C = x.size(3);
  TORCH_CHECK(H % ws == 0 && W % ws == 0, "WindowPartition: ", H, "x", W, " is not a multiple of the window ", ws);
  return x.reshape({B, H / ws, ws, W / ws, ws, C}).permute({0, 1, 3, 2, 4, 5}).reshape({-1, ws * ws, C});
}

torch::Tensor WindowReverse(const torch::Tensor& windows, int64_t ws, int64_t H, int64_t W) {
  TORCH_CHECK(windows.dim() == 3 && windows.size(1) == ws * ws, "WindowReverse: windows must be [B*nW, ", ws * ws,
              ", C], got ", windows.sizes());
  const int64_t nW = (H / ws) * (W / ws);
  TORCH_CHECK(windows.size(0) % nW == 0, "WindowReverse: ", windows.size(0), " windows for ", nW, " per map");
  const int64_t B = windows.size(0) / nW, C = windows.size(2);
  return windows.reshape({B, H / ws, W / ws, ws, ws, C}).permute({0, 1, 3, 2, 4, 5}).reshape({B, H, W, C});
}

torch::Tensor RelativePositionIndex(int64_t ws) {
  const int64_t N = ws * ws;
  // host: filled through an accessor; a registered buffer, so module->to() moves it
  torch::Tensor idx = torch::empty({N, N}, torch::kLong);
  auto a = idx.accessor<int64_t, 2>();
  for (int64_t i = 0; i < N; ++i) {
    for (int64_t j = 0; j < N; ++j) {
      a[i][j] = (i / ws - j / ws + ws - 1) * (2 * ws - 1) + (i % ws - j % ws + ws - 1);
    }
  }
  return idx;
}

WindowGeometry MakeWindowGeometry(int64_t H, int64_t W, int64_t ws, int64_t shift, c10::Device device) {
  TORCH_CHECK(H > 0 && W > 0 && ws > 0, "MakeWindowGeometry: bad size ", H, "x", W, " window ", ws);
  TORCH_CHECK(shift >= 0 && shift < ws, "MakeWindowGeometry: shift ", shift, " must be in [0, ", ws, ")");
  WindowGeometry g;
  g.H = H;
  g.W = W;
  g.ws = ws;
  g.Hp = RoundUp(H, ws);
  g.Wp = RoundUp(W, ws);
  g.shift_h = g.Hp > ws ? shift : 0;
  g.shift_w = g.Wp > ws ? shift : 0;
  g.num_windows = (g.Hp / ws) * (g.Wp / ws);
  if (g.Hp == H && g.Wp == W && g.shift_h == 0 && g.shift_w == 0) return g;

  // Region labels of the rolled padded map, and which rolled positions hold real tokens.
  // host: filled through an accessor; the mask made from it moves to `device` below
  torch::Tensor label = torch::empty({g.Hp, g.Wp}, torch::kLong);
  torch::Tensor valid = torch::zeros({g.Hp, g.Wp}, torch::kBool);  // host: as label
  auto la = label.accessor<int64_t, 2>();
  for (int64_t r = 0; r < g.Hp; ++r) {
    for (int64_t c = 0; c < g.Wp; ++c) la[r][c] = Region(r, g.Hp, ws, g.shift_h) * 3 + Region(c, g.Wp, ws, g.shift_w);
  }
  valid.narrow(0, 0, H).narrow(1, 0, W).fill_(true);
  valid = torch::roll(valid, {-g.shift_h, -g.shift_w}, {0, 1});
  const torch::Tensor lw = WindowPartition(label.view({1, g.Hp, g.Wp, 1}), ws).squeeze(-1);  // [nW, N]
  const torch::Tensor vw = WindowPartition(valid.view({1, g.Hp, g.Wp, 1}), ws).squeeze(-1);
  g.allowed = lw.unsqueeze(2).eq(lw.unsqueeze(1)).logical_and(vw.unsqueeze(1));  // [nW, N(query), N(key)]
  g.allowed = g.allowed.to(device);
  return g;
}

// --- WindowAttention -------------------------------------------------------------------------

WindowAttentionImpl::WindowAttentionImpl(int64_t dim, int64_t heads, int64_t ws, bool cross)
    : dim_(dim), heads_(heads), ws_(ws), cross_(cross) {
  TORCH_CHECK(dim > 0 && heads > 0 && dim % heads == 0, "WindowAttention: dim ", dim, " must be a multiple of heads ",
              heads);
  TORCH_CHECK(ws > 0, "WindowAttention: window must be positive");
  if (cross) {
    q = register_module("q", nn::Linear(dim, dim));
    kv = register_module("kv", nn::Linear(dim, 2 * dim));
  } else {
    qkv = register_module("qkv", nn::Linear(dim, 3 * dim));
  }
  proj = register_module("proj", nn::Linear(dim, dim));
  // host: drawn on the CPU (the seeded init below); module->to() moves the parameter
  relative_position_bias_table =
      register_parameter("relative_position_bias_table", torch::empty({(2 * ws - 1) * (2 * ws - 1), heads}));
  TruncNormal_(relative_position_bias_table, 0.02);
  relative_position_index = register_buffer("relative_position_index", RelativePositionIndex(ws));
}

torch::Tensor WindowAttentionImpl::RelativeBias() const {
  const int64_t N = ws_ * ws_;
  return relative_position_bias_table.index_select(0, relative_position_index.view(-1))
      .view({N, N, heads_})
      .permute({2, 0, 1});
}

torch::Tensor WindowAttentionImpl::forward(const torch::Tensor& xq, const torch::Tensor& xkv,
                                           const torch::Tensor& allowed, int64_t num_windows) {
  const int64_t N = ws_ * ws_, hd = dim_ / heads_;
  TORCH_CHECK(xq.dim() == 3 && xq.size(1) == N && xq.size(2) == dim_, "WindowAttention: query windows must be [B*nW, ",
              N, ", ", dim_, "], got ", xq.sizes());
  const int64_t bwq = xq.size(0);
  torch::Tensor qh, kh, vh;  // [Bw, heads, N, hd]
  if (cross_) {
    TORCH_CHECK(xkv.defined() && xkv.dim() == 3 && xkv.size(1) == N && xkv.size(2) == dim_,
                "WindowAttention (cross): key/value windows must be [B*nW, ", N, ", ", dim_, "]");
    qh = q(xq).view({bwq, N, heads_, hd}).permute({0, 2, 1, 3});
    const torch::Tensor t = kv(xkv).view({xkv.size(0), N, 2, heads_, hd}).permute({2, 0, 3, 1, 4});
    kh = t[0];
    vh = t[1];
  } else {
    const torch::Tensor t = qkv(xq).view({bwq, N, 3, heads_, hd}).permute({2, 0, 3, 1, 4});
    qh = t[0];
    kh = t[1];
    vh = t[2];
  }
  const int64_t bwk = kh.size(0);
  TORCH_CHECK(num_windows > 0 && bwk % num_windows == 0 && bwq % bwk == 0, "WindowAttention: ", bwq, " query and ", bwk,
              " key windows do not fit ", num_windows,
              " windows per map with a query batch a multiple of the memory batch");
  const int64_t bk = bwk / num_windows, r = bwq / bwk;
  // [Bk, R, nW, heads, N, hd]: every query map of a group of R reads the same memory map.
  const torch::Tensor q6 = (qh * std::pow(static_cast<double>(hd), -0.5)).reshape({bk, r, num_windows, heads_, N, hd});
  const torch::Tensor k6 = kh.reshape({bk, 1, num_windows, heads_, N, hd});
  const torch::Tensor v6 = vh.reshape({bk, 1, num_windows, heads_, N, hd});
  torch::Tensor logits = torch::matmul(q6, k6.transpose(-2, -1)) + RelativeBias();
  if (allowed.defined()) {
    TORCH_CHECK(allowed.sizes() == torch::IntArrayRef({num_windows, N, N}), "WindowAttention: mask must be [",
                num_windows, ", ", N, ", ", N, "], got ", allowed.sizes());
    // A geometry made for another device (MakeWindowGeometry's default is the host) still works.
    const torch::Tensor allowed_here = allowed.device() == logits.device() ? allowed : allowed.to(logits.device());
    logits = logits.masked_fill(allowed_here.logical_not().view({1, 1, num_windows, 1, N, N}), kMaskedLogit);
  }
  const torch::Tensor out = torch::matmul(torch::softmax(logits, -1), v6);  // [Bk, R, nW, heads, N, hd]
  return proj(out.reshape({bwq, heads_, N, hd}).transpose(1, 2).reshape({bwq, N, dim_}));
}

torch::Tensor ShiftedWindowAttention(WindowAttentionImpl& attn, const torch::Tensor& query, const torch::Tensor& memory,
                                     const WindowGeometry& g, double pad_value) {
  TORCH_CHECK(query.dim() == 4 && query.size(1) == g.H && query.size(2) == g.W,
              "ShiftedWindowAttention: query must be [B, ", g.H, ", ", g.W, ", C], got ", query.sizes());
  TORCH_CHECK(g.ws == attn.window(), "ShiftedWindowAttention: geometry window ", g.ws, " != attention window ",
              attn.window());
  TORCH_CHECK(attn.cross() == memory.defined(),
              "ShiftedWindowAttention: cross-attention needs a memory map and "
              "self-attention takes none");
  const bool shifted = g.shift_h != 0 || g.shift_w != 0;
  auto to_windows = [&](const torch::Tensor& x) {
    TORCH_CHECK(x.dim() == 4 && x.size(1) == g.H && x.size(2) == g.W, "ShiftedWindowAttention: map must be [B, ", g.H,
                ", ", g.W, ", C], got ", x.sizes());
    torch::Tensor p = x;
    if (g.Hp != g.H || g.Wp != g.W) p = torch::constant_pad_nd(x, {0, 0, 0, g.Wp - g.W, 0, g.Hp - g.H}, pad_value);
    if (shifted) p = torch::roll(p, {-g.shift_h, -g.shift_w}, {1, 2});
    return WindowPartition(p, g.ws);
  };
  const torch::Tensor kv_windows = memory.defined() ? to_windows(memory) : torch::Tensor();
  torch::Tensor out =
      WindowReverse(attn.forward(to_windows(query), kv_windows, g.allowed, g.num_windows), g.ws, g.Hp, g.Wp);
  if (shifted) out = torch::roll(out, {g.shift_h, g.shift_w}, {1, 2});
  if (g.Hp != g.H || g.Wp != g.W) out = out.narrow(1, 0, g.H).narrow(2, 0, g.W);
  return out;
}

torch::Tensor DropPath(const torch::Tensor& x, double p, bool training) {
  if (!training || p <= 0.0) return x;
  const double keep = 1.0 - p;
  std::vector<int64_t> shape(x.dim(), 1);
  shape[0] = x.size(0);
  const torch::Tensor mask = torch::empty(shape, x.options()).bernoulli_(keep);
  return x * mask / keep;
}

// --- SwinBlock -------------------------------------------------------------------------------

SwinBlockImpl::SwinBlockImpl(const SwinBlockOptions& o) : options_(o) {
  TORCH_CHECK(o.shift >= 0 && o.shift < o.window, "SwinBlock: shift ", o.shift, " must be in [0, ", o.window, ")");
  const int64_t hidden = static_cast<int64_t>(std::llround(o.dim * o.mlp_ratio));
  TORCH_CHECK(hidden > 0, "SwinBlock: mlp_ratio ", o.mlp_ratio, " gives no hidden units");
  norm1 = register_module("norm1", nn::LayerNorm(nn::LayerNormOptions({o.dim})));
  attn = register_module("attn", WindowAttention(o.dim, o.heads, o.window, /*cross=*/false));
  norm2 = register_module("norm2", nn::LayerNorm(nn::LayerNormOptions({o.dim})));
  if (o.cross_attention) {
    norm_memory = register_module("norm_memory", nn::LayerNorm(nn::LayerNormOptions({o.dim})));
    cross_attn = register_module("cross_attn", WindowAttention(o.dim, o.heads, o.window, /*cross=*/true));
    norm3 = register_module("norm3", nn::LayerNorm(nn::LayerNormOptions({o.dim})));
  }
  mlp = register_module(
      "mlp",
      nn::Sequential({{"fc1", nn::Linear(o.dim, hidden)}, {"act", nn::GELU()}, {"fc2", nn::Linear(hidden, o.dim)}}));
}

torch::Tensor SwinBlockImpl::forward(const torch::Tensor& x, const WindowGeometry& geometry,
                                     const torch::Tensor& memory) {
  TORCH_CHECK(options_.cross_attention == memory.defined(),
              "SwinBlock: a decoder block needs the encoder memory and "
              "an encoder block takes none");
  const bool train = is_training();
  // The fused path reads host memory: inputs, mask and weights all on the CPU.
  const bool on_cpu =
      x.is_cpu() && norm1->weight.is_cpu() && (!geometry.allowed.defined() || geometry.allowed.is_cpu());
  if (options_.fused_inference && !train && !at::GradMode::is_enabled() && SwinBlockInferenceSupports(*this) &&
      on_cpu && x.scalar_type() == at::kFloat && norm1->weight.scalar_type() == at::kFloat &&
      (!memory.defined() || (memory.is_cpu() && memory.scalar_type() == at::kFloat))) {
    return SwinBlockInference(*this, x, geometry, memory);
  }
  const double p = options_.drop_path;
  torch::Tensor h = x + DropPath(ShiftedWindowAttention(*attn, norm1(x), {}, geometry), p, train);
  if (options_.cross_attention) {
    h = h + DropPath(ShiftedWindowAttention(*cross_attn, norm2(h), norm_memory(memory), geometry), p, train);
    return h + DropPath(mlp->forward(norm3(h)), p, train);
  }
  return h + DropPath(mlp->forward(norm2(h)), p, train);
}

// --- SwinStage -------------------------------------------------------------------------------

SwinStageImpl::SwinStageImpl(const SwinBlockOptions& block_options, int64_t depth,
                             const std::vector<double>& drop_path) {
  TORCH_CHECK(static_cast<int64_t>(drop_path.size()) == depth, "SwinStage: ", drop_path.size(), " drop_path rates for ",
              depth, " blocks");
  blocks = register_module("blocks", nn::ModuleList());
  for (int64_t i = 0; i < depth; ++i) {
    SwinBlockOptions o = block_options;
    o.shift = (i % 2 == 1) ? o.window / 2 : 0;
    o.drop_path = drop_path[i];
    blocks->push_back(SwinBlock(o));
  }
}

torch::Tensor SwinStageImpl::forward(const torch::Tensor& x, const torch::Tensor& memory) {
  if (blocks->size() == 0) return x;
  const int64_t ws = blocks->at<SwinBlockImpl>(0).options().window;
  const WindowGeometry plain = MakeWindowGeometry(x.size(1), x.size(2), ws, 0, x.device());
  const WindowGeometry shifted = MakeWindowGeometry(x.size(1), x.size(2), ws, ws / 2, x.device());
  torch::Tensor h = x;
  for (size_t i = 0; i < blocks->size(); ++i) {
    SwinBlockImpl& block = blocks->at<SwinBlockImpl>(i);
    h = block.forward(h, block.options().shift == 0 ? plain : shifted, memory);
  }
  return h;
}

}  // namespace tbp::plugins::stpt
