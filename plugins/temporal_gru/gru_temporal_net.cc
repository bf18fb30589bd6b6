#include "plugins/temporal_gru/gru_temporal_net.h"

namespace tbp::plugins::gru {

StatusOr<GruNetOptions> GruNetConfigFromOptions(const GruOptions& options, const model::TemporalShape& shape) {
  TBP_RET_CHECK(shape.bev_channels >= 1, "GruTemporalModel: bev_channels must be >= 1, got " << shape.bev_channels);
  TBP_RET_CHECK(shape.state_channels >= 2,
                "GruTemporalModel: state_channels must be >= 2 (blocks halve it), got " << shape.state_channels);
  TBP_RET_CHECK(shape.past_frames >= 1, "GruTemporalModel: past_frames must be >= 1, got " << shape.past_frames);
  // With no future step the GRU would have nothing to do and its weights no gradient.
  TBP_RET_CHECK(shape.future_frames >= 1, "GruTemporalModel: future_frames must be >= 1, got " << shape.future_frames);
  TBP_RET_CHECK(options.latent_channels() >= 1,
                "GruOptions.latent_channels must be >= 1, got " << options.latent_channels());
  TBP_RET_CHECK(options.gru_blocks() >= 1, "GruOptions.gru_blocks must be >= 1, got " << options.gru_blocks());
  TBP_RET_CHECK(options.res_layers() >= 0, "GruOptions.res_layers must be >= 0, got " << options.res_layers());
  TBP_RET_CHECK(options.temporal_blocks() >= 0,
                "GruOptions.temporal_blocks must be >= 0 (0 = past_frames - 1), got " << options.temporal_blocks());
  GruNetOptions net;
  net.bev_channels = shape.bev_channels;
  net.state_channels = shape.state_channels;
  net.future_frames = shape.future_frames;
  net.latent_channels = options.latent_channels();
  net.temporal_blocks = options.temporal_blocks() > 0 ? options.temporal_blocks() : shape.past_frames - 1;
  net.gru_blocks = options.gru_blocks();
  net.res_layers = options.res_layers();
  net.pyramid_pooling = options.pyramid_pooling();
  return net;
}

GruTemporalNetImpl::GruTemporalNetImpl(const GruNetOptions& options) : options_(options) {
  temporal = register_module("temporal", FieryTemporal(options.bev_channels, options.state_channels,
                                                       options.temporal_blocks, options.pyramid_pooling));
  // host: drawn on the CPU (the seeded draw); module->to() moves the parameter
  future_input =
      register_parameter("future_input", torch::randn({options.future_frames, options.latent_channels, 1, 1}));
  future = register_module("future", FuturePrediction(options.latent_channels, options.state_channels,
                                                      options.gru_blocks, options.res_layers));
}

torch::Tensor GruTemporalNetImpl::FutureInputs(int64_t batch, int64_t rows, int64_t cols) const {
  return future_input.unsqueeze(0).expand({batch, -1, -1, rows, cols});
}

torch::Tensor GruTemporalNetImpl::Present(const torch::Tensor& bev_seq) { return temporal(bev_seq); }

torch::Tensor GruTemporalNetImpl::forward(const torch::Tensor& bev_seq) {
  const torch::Tensor s0 = Present(bev_seq);                                                   // [B, C, X, Y]
  const torch::Tensor futures = future(FutureInputs(s0.size(0), s0.size(2), s0.size(3)), s0);  // [B, T', C, X, Y]
  return torch::cat({s0.unsqueeze(1), futures}, 1);
}

}  // namespace tbp::plugins::gru
