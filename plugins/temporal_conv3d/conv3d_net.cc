#include "plugins/temporal_conv3d/conv3d_net.h"

#include "plugins/temporal_conv3d/conv3d_options.pb.h"

namespace tbp::plugins {

StatusOr<Conv3dNetOptions> Conv3dNetConfigFromOptions(const Conv3dOptions& options, const model::TemporalShape& shape) {
  Conv3dNetOptions out;
  StpnOptions& stpn = out.stpn;
  stpn.in_channels = shape.bev_channels;
  if (options.widths_size() > 0) stpn.widths.assign(options.widths().begin(), options.widths().end());
  stpn.temporal_stages = options.temporal_stages();
  stpn.valid_time_conv = options.valid_time_conv();
  stpn.time_steps = shape.past_frames;
  stpn.rows = shape.rows;
  stpn.cols = shape.cols;
  stpn.min_size = options.min_size();
  out.state_channels = shape.state_channels;
  out.future_frames = shape.future_frames;

  // The same checks as the module's constructor, as a Status with the option names.
  const int64_t num_stages = static_cast<int64_t>(stpn.widths.size()) - 1;
  TBP_RET_CHECK(shape.bev_channels > 0 && shape.state_channels > 0 && shape.past_frames > 0 &&
                    shape.future_frames >= 0 && shape.rows > 0 && shape.cols > 0,
                "Conv3dTemporalModel: bev_channels, state_channels, past_frames, rows and cols must be "
                "positive and future_frames >= 0");
  TBP_RET_CHECK(num_stages >= 1, "Conv3dOptions.widths needs at least 2 entries (per-frame width + one stage), got "
                                     << stpn.widths.size());
  for (int64_t c : stpn.widths) TBP_RET_CHECK(c > 0, "Conv3dOptions.widths must be positive, got " << c);
  TBP_RET_CHECK(stpn.temporal_stages >= 0 && stpn.temporal_stages <= num_stages,
                "Conv3dOptions.temporal_stages must be in [0, " << num_stages << "], got " << stpn.temporal_stages);
  TBP_RET_CHECK(!stpn.valid_time_conv || stpn.time_steps >= 2 * stpn.temporal_stages + 1,
                "Conv3dOptions.valid_time_conv with "
                    << stpn.temporal_stages << " temporal stages needs T+1 >= " << 2 * stpn.temporal_stages + 1
                    << " past frames, got " << stpn.time_steps);
  TBP_RET_CHECK(stpn.min_size >= 1, "Conv3dOptions.min_size must be >= 1, got " << stpn.min_size);
  return out;
}

Conv3dNetImpl::Conv3dNetImpl(const Conv3dNetOptions& options) : options_(options) {
  TORCH_CHECK(options.state_channels > 0 && options.future_frames >= 0,
              "Conv3dNet: state_channels must be positive and future_frames >= 0");
  stpn = register_module("stpn", Stpn(options.stpn));
  head = register_module("head", torch::nn::Conv2d(torch::nn::Conv2dOptions(
                                     options.stpn.widths[0], (options.future_frames + 1) * options.state_channels, 1)));
}

torch::Tensor Conv3dNetImpl::forward(const torch::Tensor& bev_seq) {
  const torch::Tensor present = stpn->forward(bev_seq);  // [B, w0, X, Y]
  const torch::Tensor states = head(present);            // [B, (T'+1)*C_state, X, Y]
  return states.view(
      {states.size(0), options_.future_frames + 1, options_.state_channels, states.size(2), states.size(3)});
}

}  // namespace tbp::plugins
