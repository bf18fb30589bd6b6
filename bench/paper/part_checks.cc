#include "bench/paper/part_checks.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <functional>

#include "bench/paper/mac_counter.h"
#include "model/backbone/resnet_fpn.h"
#include "model/graph_model.h"
#include "model/heads/bev_decoder.h"
#include "model/model_part.h"
#include "model/posesync/posesync_encoder.h"
#include "plugins/temporal_stpt/swin.h"
#include "stages/image_decode/image_decode_options.pb.h"
#include "stages/temporal_model/temporal_model_node.h"

namespace tbp::bench {
namespace {

double Seconds(const std::function<void()>& fn) {
  const auto start = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) { return (a - b).abs().max().item<double>(); }

// The sampling work of one PoseSync frame: 5 MACs (4 bilinear taps and the weight) per channel
// per point, for every query's self-attention points and every hit camera's cross-attention
// points, per layer.
double SamplingGmac(const stages::PoseSyncEncoderConfig& c, const torch::Tensor& mask) {
  const double hits = mask.any(-1).sum().item<double>();  // (camera, query) pairs
  const double queries = static_cast<double>(c.rows * c.cols), cd = c.cross.embed_dims / c.cross.heads;
  const double sa = c.self_attention ? queries * c.cross.heads * 2 * c.self_attention_points * cd * 5 : 0;
  const double ca = hits * c.cross.heads * c.cross.levels * c.cross.points * cd * 5;
  return c.layers * (sa + ca) / 1e9;
}

}  // namespace

StatusOr<std::pair<int64_t, int64_t>> DecodeImageSize(const GraphConfig& config) {
  TBP_ASSIGN_OR_RETURN(const ImageDecodeOptions decode, OptionsOfNode<ImageDecodeOptions>(config, "ImageDecodeNode"));
  return std::pair<int64_t, int64_t>{decode.height(), decode.width()};
}

std::vector<std::pair<int64_t, int64_t>> BackboneLevelSizes(int64_t height, int64_t width, int64_t levels) {
  std::vector<std::pair<int64_t, int64_t>> sizes;
  int64_t h = height / 8, w = width / 8;
  for (int64_t l = 0; l < levels; ++l, h = (h + 1) / 2, w = (w + 1) / 2) sizes.emplace_back(h, w);
  return sizes;
}

StatusOr<double> BackboneSeconds(const GraphConfig& config, int images, int runs) {
  TBP_ASSIGN_OR_RETURN(std::vector<stages::GraphModelPart> parts, stages::BuildGraphModel(config));
  TBP_ASSIGN_OR_RETURN(const auto size, DecodeImageSize(config));
  for (const auto& p : parts) {
    auto* resnet = dynamic_cast<stages::ResNetFpnImpl*>(p.module.get());
    if (resnet == nullptr) continue;
    resnet->eval();
    c10::InferenceMode inference;
    const torch::Tensor x = torch::randn({images, 3, size.first, size.second});
    std::vector<double> t;
    resnet->forward(x);
    for (int i = 0; i < runs; ++i) t.push_back(Seconds([&] { resnet->forward(x); }));
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
  }
  return InvalidArgumentError("the graph has no ResNet-FPN backbone");
}

StatusOr<std::vector<PartCheck>> CheckParts(const GraphConfig& config) {
  TBP_ASSIGN_OR_RETURN(const auto image_size, DecodeImageSize(config));
  TBP_ASSIGN_OR_RETURN(std::vector<stages::GraphModelPart> parts, stages::BuildGraphModel(config));
  std::shared_ptr<torch::nn::Module> backbone, encoder, map_head, heads;
  for (const auto& p : parts) {
    p.module->eval();
    if (p.part == "backbone") backbone = p.module;
    if (p.part == "encoder") encoder = p.module;
    if (p.part == "map_head") map_head = p.module;
    if (p.part == "heads") heads = p.module;
  }
  TBP_ASSIGN_OR_RETURN(const TemporalModelOptions temporal_options,
                       OptionsOfNode<TemporalModelOptions>(config, "TemporalModelNode"));
  std::unique_ptr<stages::TemporalModel> temporal;
  TBP_RETURN_IF_ERROR(stages::RunSeeded("temporal", temporal_options.init().seed(), [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(temporal, stages::CreateTemporalModel(temporal_options));
    return OkStatus();
  }));
  temporal->module()->eval();
  auto* resnet = dynamic_cast<stages::ResNetFpnImpl*>(backbone.get());
  auto* posesync = dynamic_cast<stages::PoseSyncEncoderImpl*>(encoder.get());
  auto* hd = dynamic_cast<stages::HdMapHeadImpl*>(map_head.get());
  auto* bev_heads = dynamic_cast<stages::BevHeadsImpl*>(heads.get());
  TBP_RET_CHECK(resnet && posesync && hd && bev_heads,
                "the graph is not the paper TBP-Former (ResNet-FPN backbone, "
                "PoseSync encoder, HD-map head, heads)");
  const stages::PoseSyncEncoderConfig& pc = posesync->config();
  const int64_t state_channels = bev_heads->in_channels(), future = temporal_options.future_frames();
  torch::NoGradGuard no_grad;
  torch::manual_seed(7);
  std::vector<PartCheck> checks;

  {  // Backbone, one camera image.
    PartCheck c{"backbone", "one camera image"};
    const torch::Tensor image = torch::randn({1, 3, image_size.first, image_size.second});
    MacCounter counter;
    c.reference_s = Seconds([&] { resnet->forward(image); });
    c.gmac = counter.macs() / 1e9;
    checks.push_back(c);
  }
  {  // PoseSync, one frame: a camera sees a pillar with probability 1/4 (1.5 cameras on average).
    PartCheck c{"posesync", "one frame"};
    std::vector<torch::Tensor> feats;
    for (const auto& [h, w] : BackboneLevelSizes(image_size.first, image_size.second, pc.cross.levels)) {
      feats.push_back(torch::randn({1, pc.cameras, pc.cross.embed_dims, h, w}));
    }
    const int64_t q = pc.rows * pc.cols;
    const torch::Tensor ref = torch::rand({1, pc.cameras, q, pc.anchors, 2}) * 1.2 - 0.1;
    const torch::Tensor mask = (torch::rand({1, pc.cameras, q, 1}) < 0.25).expand({1, pc.cameras, q, pc.anchors}) &
                               ref.select(-1, 0).gt(0) & ref.select(-1, 0).lt(1) & ref.select(-1, 1).gt(0) &
                               ref.select(-1, 1).lt(1);
    torch::Tensor fused, reference;
    posesync->forward(feats, ref, mask);  // warm-up: workspaces, oneDNN primitives
    c.fused_s = Seconds([&] { fused = posesync->forward(feats, ref, mask); });
    posesync->set_fused_inference(false);
    {
      MacCounter counter;
      c.reference_s = Seconds([&] { reference = posesync->forward(feats, ref, mask); });
      c.gmac = counter.macs() / 1e9 + SamplingGmac(pc, mask);
    }
    posesync->set_fused_inference(true);
    c.max_abs_diff = MaxAbsDiff(fused, reference);
    c.max_abs = reference.abs().max().item<double>();
    checks.push_back(c);
  }
  const torch::Tensor bev_seq = torch::randn({1, 3, pc.cross.embed_dims, pc.rows, pc.cols});
  torch::Tensor map_feat;
  {  // HD-map head, one sample.
    PartCheck c{"map_head", "one sample"};
    MacCounter counter;
    c.reference_s = Seconds([&] { map_feat = hd->forward(bev_seq.select(1, 2)).map_feat; });
    c.gmac = counter.macs() / 1e9;
    checks.push_back(c);
  }
  torch::Tensor states;
  {  // The temporal model, one sample.
    PartCheck c{"temporal", "one sample"};
    torch::Tensor fused;
    temporal->Forward(bev_seq, map_feat);  // warm-up
    c.fused_s = Seconds([&] { fused = temporal->Forward(bev_seq, map_feat); });
    const auto set_fused = [&](bool on) {
      for (const auto& m : temporal->module()->modules()) {
        if (auto* block = dynamic_cast<plugins::stpt::SwinBlockImpl*>(m.get())) block->set_fused_inference(on);
      }
    };
    set_fused(false);
    {
      MacCounter counter;
      c.reference_s = Seconds([&] { states = temporal->Forward(bev_seq, map_feat); });
      c.gmac = counter.macs() / 1e9;
    }
    set_fused(true);
    c.max_abs_diff = MaxAbsDiff(fused, states);
    c.max_abs = states.abs().max().item<double>();
    checks.push_back(c);
  }
  {  // Heads, one sample (T'+1 states).
    PartCheck c{"heads", "one sample"};
    const torch::Tensor input = states.defined() && states.size(2) == state_channels
                                    ? states
                                    : torch::randn({1, future + 1, state_channels, pc.rows, pc.cols});
    MacCounter counter;
    c.reference_s = Seconds([&] { bev_heads->forward(input); });
    c.gmac = counter.macs() / 1e9;
    checks.push_back(c);
  }
  return checks;
}

}  // namespace tbp::bench
