#include "plugins/temporal_stpt/stpt.h"

#include "core/distributed/sync_batch_norm.h"

#include <cmath>

namespace tbp::plugins::stpt {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

namespace {

std::vector<int64_t> ToVector(const google::protobuf::RepeatedField<int32_t>& field) {
  return std::vector<int64_t>(field.begin(), field.end());
}

// linspace(from, to, n) as doubles; n = 1 gives {from}.
std::vector<double> Linspace(double from, double to, int64_t n) {
  std::vector<double> out;
  for (int64_t i = 0; i < n; ++i) out.push_back(n == 1 ? from : from + (to - from) * i / (n - 1));
  return out;
}

std::vector<double> Slice(const std::vector<double>& v, int64_t begin, int64_t count) {
  return std::vector<double>(v.begin() + begin, v.begin() + begin + count);
}

// z [B*(T'+1), h, w, D] (row b*(T'+1) + t) plus a term that broadcasts over [B, T'+1, h, w, D].
torch::Tensor AddOverSamplesAndTimes(const torch::Tensor& z, const torch::Tensor& term, int64_t B, int64_t times) {
  return (z.reshape({B, times, z.size(1), z.size(2), z.size(3)}) + term).reshape(z.sizes());
}

}  // namespace

StatusOr<StptConfig> StptConfigFromOptions(const StptOptions& o, const model::TemporalShape& shape) {
  TBP_RET_CHECK(shape.bev_channels > 0 && shape.state_channels > 0 && shape.past_frames > 0 &&
                    shape.future_frames >= 0 && shape.rows > 0 && shape.cols > 0 && shape.map_channels >= 0,
                "StptTemporalModel: bad shape (C_bev "
                    << shape.bev_channels << ", C_state " << shape.state_channels << ", T+1 " << shape.past_frames
                    << ", T' " << shape.future_frames << ", " << shape.rows << "x" << shape.cols << ")");
  StptConfig c;
  c.shape = shape;
  const int64_t s = shape.state_channels;
  c.dims = o.dims_size() > 0 ? ToVector(o.dims()) : std::vector<int64_t>{s, s, 2 * s, 2 * s};
  const size_t levels = c.dims.size();
  if (o.heads_size() > 0) {
    c.heads = ToVector(o.heads());
  } else {
    for (int64_t d : c.dims) {
      int64_t h = std::max<int64_t>(1, d / 16);
      while (h > 1 && d % h != 0) --h;
      c.heads.push_back(h);
    }
  }
  c.encoder_depths = o.encoder_depths_size() > 0 ? ToVector(o.encoder_depths()) : std::vector<int64_t>(levels, 2);
  c.decoder_depths = o.decoder_depths_size() > 0 ? ToVector(o.decoder_depths()) : std::vector<int64_t>(levels, 2);
  TBP_RET_CHECK(c.heads.size() == levels && c.encoder_depths.size() == levels && c.decoder_depths.size() == levels,
                "StptOptions: dims (" << levels << "), heads (" << c.heads.size() << "), encoder_depths ("
                                      << c.encoder_depths.size() << ") and decoder_depths (" << c.decoder_depths.size()
                                      << ") must have one entry per level");
  for (size_t l = 0; l < levels; ++l) {
    TBP_RET_CHECK(
        c.dims[l] > 0 && c.heads[l] > 0 && c.dims[l] % c.heads[l] == 0,
        "StptOptions: level " << l << ": dims " << c.dims[l] << " must be a positive multiple of heads " << c.heads[l]);
    TBP_RET_CHECK(c.encoder_depths[l] >= 0 && c.decoder_depths[l] >= 0,
                  "StptOptions: level " << l << ": depths must be >= 0");
  }
  c.window = o.window();
  c.mlp_ratio = o.mlp_ratio();
  c.drop_path = o.drop_path();
  c.separate_queries = o.separate_queries();
  c.map_prior = o.map_prior();
  c.decoder_skip = o.decoder_skip();
  c.decoder_time_embedding = o.decoder_time_embedding();
  c.decoder_skip_motion = o.decoder_skip_motion();
  TBP_RET_CHECK(!c.decoder_skip_motion || c.decoder_skip,
                "StptOptions: decoder_skip_motion convolves the skip, so it needs decoder_skip: true");
  c.fused_inference = o.fused_inference();
  TBP_RET_CHECK(c.window > 0, "StptOptions: window must be positive, got " << c.window);
  TBP_RET_CHECK(c.mlp_ratio > 0, "StptOptions: mlp_ratio must be positive, got " << c.mlp_ratio);
  TBP_RET_CHECK(c.drop_path >= 0 && c.drop_path < 1, "StptOptions: drop_path must be in [0, 1), got " << c.drop_path);
  return c;
}

std::vector<int64_t> StptLevelSizes(int64_t n, int64_t levels) {
  std::vector<int64_t> sizes;
  for (int64_t l = 0; l < levels; ++l) {
    sizes.push_back(n);
    n = (n + 1) / 2;  // conv3x3, stride 2, pad 1
  }
  return sizes;
}

torch::Tensor SinusoidalTimeEncoding(int64_t times, int64_t channels) {
  // host: filled through an accessor; registered as a buffer, so module->to() moves it
  torch::Tensor pe = torch::zeros({times, channels});
  auto a = pe.accessor<float, 2>();
  for (int64_t t = 0; t < times; ++t) {
    for (int64_t c = 0; c < channels; ++c) {
      const double freq = std::pow(10000.0, -static_cast<double>(c - c % 2) / channels);
      a[t][c] = static_cast<float>(c % 2 == 0 ? std::sin(t * freq) : std::cos(t * freq));
    }
  }
  return pe;
}

namespace {

// Stochastic-depth rate of every block: rising over the encoder blocks in order, falling over
// the decoder blocks in order (stpt.h, Depth).
struct DropPathSchedule {
  std::vector<double> encoder, decoder;
};

DropPathSchedule MakeDropPathSchedule(const StptConfig& config) {
  int64_t enc_total = 0, dec_total = 0;
  for (size_t l = 0; l < config.dims.size(); ++l) {
    enc_total += config.encoder_depths[l];
    dec_total += config.decoder_depths[l];
  }
  return {Linspace(0.0, config.drop_path, enc_total), Linspace(config.drop_path, 0.0, dec_total)};
}

SwinBlockOptions LevelBlockOptions(const StptConfig& config, int64_t l, bool cross_attention) {
  SwinBlockOptions b;
  b.dim = config.dims[l];
  b.heads = config.heads[l];
  b.window = config.window;
  b.mlp_ratio = config.mlp_ratio;
  b.cross_attention = cross_attention;
  b.fused_inference = config.fused_inference;
  return b;
}

// The registration steps of StptModelImpl's constructor, in the order it runs them: that order
// fixes the parameters' order, their checkpoint names and the random draws of their init.
void RegisterStem(StptModelImpl& m, const StptConfig& config) {
  const model::TemporalShape& sh = config.shape;
  m.stem = m.register_module(
      "stem",
      nn::Sequential(
          {{"conv",
            nn::Conv2d(nn::Conv2dOptions(sh.past_frames * sh.bev_channels, config.dims[0], 3).padding(1).bias(false))},
           {"bn", dist::SyncableBatchNorm2d(config.dims[0])},
           {"relu", nn::ReLU()}}));
}

void RegisterEncoder(StptModelImpl& m, const StptConfig& config, const std::vector<double>& drop_path) {
  m.downsample = m.register_module("downsample", nn::ModuleList());
  m.encoder = m.register_module("encoder", nn::ModuleList());
  int64_t at = 0;
  for (int64_t l = 0; l < static_cast<int64_t>(config.dims.size()); ++l) {
    if (l > 0) {
      m.downsample->push_back(
          nn::Conv2d(nn::Conv2dOptions(config.dims[l - 1], config.dims[l], 3).stride(2).padding(1)));
    }
    const int64_t depth = config.encoder_depths[l];
    m.encoder->push_back(
        SwinStage(LevelBlockOptions(config, l, /*cross_attention=*/false), depth, Slice(drop_path, at, depth)));
    at += depth;
  }
}

// The queries, [time_encoding] and [map_prior]; top_rows x top_cols = the coarsest level's size.
void RegisterQueries(StptModelImpl& m, const StptConfig& config, int64_t top_rows, int64_t top_cols) {
  const int64_t times = config.shape.future_frames + 1, d_top = config.dims.back();
  // With the skip the queries start at zero, so the untrained decoder is a U-Net over the
  // encoder and the times separate as the losses pull them apart; without it random queries
  // are the only thing that distinguishes the times at the start.
  const std::vector<int64_t> query_shape = {config.separate_queries ? times : 1, d_top, top_rows, top_cols};
  // host: parameters are made (and drawn) on the CPU; module->to() moves them
  m.queries =
      m.register_parameter("queries", config.decoder_skip ? torch::zeros(query_shape) : torch::randn(query_shape));
  if (!config.separate_queries) {
    m.time_encoding = m.register_buffer("time_encoding", SinusoidalTimeEncoding(times, d_top));
  }
  if (config.map_prior && config.shape.map_channels > 0) {
    m.map_prior = m.register_module("map_prior", nn::Conv2d(nn::Conv2dOptions(config.shape.map_channels, d_top, 1)));
  }
}

void RegisterDecoder(StptModelImpl& m, const StptConfig& config, const std::vector<double>& drop_path) {
  const int64_t levels = static_cast<int64_t>(config.dims.size());
  // Decoder stages are stored by level (decoder.<l>), run coarsest first.
  std::vector<int64_t> dec_begin(levels);
  for (int64_t l = levels - 1, at = 0; l >= 0; --l) {
    dec_begin[l] = at;
    at += config.decoder_depths[l];
  }
  m.decoder = m.register_module("decoder", nn::ModuleList());
  m.upsample = m.register_module("upsample", nn::ModuleList());
  for (int64_t l = 0; l < levels; ++l) {
    const int64_t depth = config.decoder_depths[l];
    m.decoder->push_back(SwinStage(LevelBlockOptions(config, l, /*cross_attention=*/true), depth,
                                   Slice(drop_path, dec_begin[l], depth)));
    if (l > 0) {
      m.upsample->push_back(
          nn::ConvTranspose2d(nn::ConvTranspose2dOptions(config.dims[l], config.dims[l - 1], 2).stride(2)));
    }
  }
}

void RegisterOutput(StptModelImpl& m, const StptConfig& config) {
  m.norm_out = m.register_module("norm_out", nn::LayerNorm(nn::LayerNormOptions({config.dims[0]})));
  m.head = m.register_module("head", nn::Conv2d(nn::Conv2dOptions(config.dims[0], config.shape.state_channels, 1)));
}

// Zeros, made last: the untrained model is exactly the one without the option (same draws
// for every other parameter), and the losses separate the times from the first step (each
// time's vector gets its own gradient).
void RegisterDecoderTime(StptModelImpl& m, const StptConfig& config) {
  const int64_t times = config.shape.future_frames + 1;
  m.decoder_time = m.register_module("decoder_time", nn::ParameterList());
  for (size_t l = 0; l < config.dims.size(); ++l) {
    // ParameterList::append keeps the tensor's requires_grad flag, so set it.
    m.decoder_time->append(
        torch::zeros({times, config.dims[l]}).requires_grad_());  // host: a CPU-built parameter, as queries
  }
}

// The identity for every time (centre tap = I), drawn from nothing, so every other
// parameter keeps its draw and the untrained model equals the one with the plain skip.
void RegisterSkipMotion(StptModelImpl& m, const StptConfig& config) {
  const int64_t times = config.shape.future_frames + 1;
  m.skip_motion = m.register_module("skip_motion", nn::ModuleList());
  for (size_t l = 0; l < config.dims.size(); ++l) {
    const int64_t d = config.dims[l];
    nn::Conv2d conv(nn::Conv2dOptions(d, times * d, 3).padding(1).bias(false));
    torch::NoGradGuard no_grad;
    conv->weight.zero_();
    for (int64_t t = 0; t < times; ++t) {
      // host: an init value copied into the CPU-built weight
      conv->weight.narrow(0, t * d, d).select(3, 1).select(2, 1).copy_(torch::eye(d));
    }
    m.skip_motion->push_back(conv);
  }
}

}  // namespace

StptModelImpl::StptModelImpl(const StptConfig& config) : config_(config) {
  const int64_t levels = static_cast<int64_t>(config.dims.size());
  TORCH_CHECK(levels >= 1 && static_cast<int64_t>(config.heads.size()) == levels &&
                  static_cast<int64_t>(config.encoder_depths.size()) == levels &&
                  static_cast<int64_t>(config.decoder_depths.size()) == levels,
              "StptModel: use StptConfigFromOptions to build the config");
  rows_ = StptLevelSizes(config.shape.rows, levels);
  cols_ = StptLevelSizes(config.shape.cols, levels);
  RegisterStem(*this, config);
  const DropPathSchedule drop_path = MakeDropPathSchedule(config);
  RegisterEncoder(*this, config, drop_path.encoder);
  RegisterQueries(*this, config, rows_.back(), cols_.back());
  RegisterDecoder(*this, config, drop_path.decoder);
  RegisterOutput(*this, config);
  if (config.decoder_time_embedding) RegisterDecoderTime(*this, config);
  if (config.decoder_skip_motion) RegisterSkipMotion(*this, config);
}

torch::Tensor StptModelImpl::forward(const torch::Tensor& bev_seq, const torch::Tensor& map_feat) {
  const model::TemporalShape& sh = config_.shape;
  TORCH_CHECK(bev_seq.dim() == 5 && bev_seq.size(1) == sh.past_frames && bev_seq.size(2) == sh.bev_channels &&
                  bev_seq.size(3) == sh.rows && bev_seq.size(4) == sh.cols,
              "StptModel: bev_seq must be [B, ", sh.past_frames, ", ", sh.bev_channels, ", ", sh.rows, ", ", sh.cols,
              "], got ", bev_seq.sizes());
  const int64_t B = bev_seq.size(0), levels = static_cast<int64_t>(config_.dims.size());
  const int64_t times = sh.future_frames + 1, d_top = config_.dims.back();

  // Encoder: NCHW for the convs, channels-last [B, h, w, D] for the Swin stages (kept as memory).
  std::vector<torch::Tensor> memory;
  torch::Tensor x = stem->forward(bev_seq.reshape({B, sh.past_frames * sh.bev_channels, sh.rows, sh.cols}));
  for (int64_t l = 0; l < levels; ++l) {
    if (l > 0) x = downsample->at<nn::Conv2dImpl>(l - 1).forward(x);
    const torch::Tensor e = encoder->at<SwinStageImpl>(l).forward(x.permute({0, 2, 3, 1}));
    memory.push_back(e);
    x = e.permute({0, 3, 1, 2});
  }

  // Queries [T'+1, D, h, w] (+ prior) folded into the batch.
  torch::Tensor q = queries;
  if (!config_.separate_queries) q = q + time_encoding.view({times, d_top, 1, 1});
  torch::Tensor z = q.unsqueeze(0).expand({B, times, d_top, rows_.back(), cols_.back()});
  if (has_map_prior()) {
    TORCH_CHECK(map_feat.defined() && map_feat.dim() == 4 && map_feat.size(0) == B &&
                    map_feat.size(1) == sh.map_channels && map_feat.size(2) == sh.rows && map_feat.size(3) == sh.cols,
                "StptModel: the map prior is on: map_feat must be [", B, ", ", sh.map_channels, ", ", sh.rows, ", ",
                sh.cols, "], got ", map_feat.defined() ? map_feat.sizes() : torch::IntArrayRef{});
    const torch::Tensor pooled =
        F::adaptive_avg_pool2d(map_feat, F::AdaptiveAvgPool2dFuncOptions({rows_.back(), cols_.back()}));
    z = z + map_prior(pooled).unsqueeze(1);
  }
  z = z.reshape({B * times, d_top, rows_.back(), cols_.back()}).permute({0, 2, 3, 1});

  for (int64_t l = levels - 1; l >= 0; --l) {
    // The encoder feature [B, 1, h, w, D] is the same for every time; the time vectors
    // [1, T'+1, 1, 1, D] the same for every sample and cell.
    if (config_.decoder_skip_motion) {
      // [B, h, w, D] -> conv -> [B, T'+1, D, h, w] -> rows b*(T'+1) + t, channels last.
      const torch::Tensor e = memory[l].permute({0, 3, 1, 2});
      const torch::Tensor per_time =
          skip_motion->at<nn::Conv2dImpl>(l).forward(e).view({B, times, config_.dims[l], e.size(2), e.size(3)});
      z = z + per_time.permute({0, 1, 3, 4, 2}).reshape(z.sizes());
    } else if (config_.decoder_skip) {
      z = AddOverSamplesAndTimes(z, memory[l].unsqueeze(1), B, times);
    }
    if (config_.decoder_time_embedding) {
      z = AddOverSamplesAndTimes(z, decoder_time->at(l).view({1, times, 1, 1, config_.dims[l]}), B, times);
    }
    z = decoder->at<SwinStageImpl>(l).forward(z, memory[l]);
    if (l > 0) {
      const torch::Tensor up = upsample->at<nn::ConvTranspose2dImpl>(l - 1).forward(z.permute({0, 3, 1, 2}));
      z = up.narrow(2, 0, rows_[l - 1]).narrow(3, 0, cols_[l - 1]).permute({0, 2, 3, 1});
    }
  }
  const torch::Tensor states = head(norm_out(z).permute({0, 3, 1, 2}));  // [B*(T'+1), C_state, X, Y]
  return states.reshape({B, times, sh.state_channels, sh.rows, sh.cols});
}

}  // namespace tbp::plugins::stpt
