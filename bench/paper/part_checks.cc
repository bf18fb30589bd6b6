#include "bench/paper/part_checks.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <functional>

#include "bench/paper/mac_counter.h"
#include "core/node_lookup.h"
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

const char* const kWho = "the paper benchmark";

double Seconds(const std::function<void()>& fn) {
  const auto start = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) { return (a - b).abs().max().item<double>(); }

// The sampling work of one PoseSync frame: 5 MACs (4 bilinear taps and the weight) per channel
// per point, for every query's self-attention points and every hit camera's cross-attention
// points, per layer.
double SamplingGmac(const model::PoseSyncEncoderConfig& c, const torch::Tensor& mask) {
  const double hits = mask.any(-1).sum().item<double>();  // (camera, query) pairs
  const double queries = static_cast<double>(c.rows * c.cols), cd = c.cross.embed_dims / c.cross.heads;
  const double sa = c.self_attention ? queries * c.cross.heads * 2 * c.self_attention_points * cd * 5 : 0;
  const double ca = hits * c.cross.heads * c.cross.levels * c.cross.points * cd * 5;
  return c.layers * (sa + ca) / 1e9;
}

// The paper model's parts as the graph's nodes build them (in eval mode), and the temporal
// model seeded as its node seeds it; the raw pointers point into `parts` and `temporal`.
struct PaperParts {
  std::vector<model::GraphModelPart> parts;
  std::unique_ptr<model::TemporalModel> temporal;
  model::ResNetFpnImpl* resnet = nullptr;
  model::PoseSyncEncoderImpl* posesync = nullptr;
  model::HdMapHeadImpl* hd = nullptr;
  model::BevHeadsImpl* bev_heads = nullptr;
  int64_t future = 0;  // the temporal model's future frames
};

StatusOr<PaperParts> BuildPaperParts(const GraphConfig& config) {
  PaperParts m;
  TBP_ASSIGN_OR_RETURN(m.parts, model::BuildGraphModel(config));
  std::shared_ptr<torch::nn::Module> backbone, encoder, map_head, heads;
  for (const auto& p : m.parts) {
    p.module->eval();
    if (p.part == "backbone") backbone = p.module;
    if (p.part == "encoder") encoder = p.module;
    if (p.part == "map_head") map_head = p.module;
    if (p.part == "heads") heads = p.module;
  }
  TBP_ASSIGN_OR_RETURN(const TemporalModelOptions temporal_options,
                       OptionsOfTheNodeOfType<TemporalModelOptions>(config, "TemporalModelNode", kWho));
  TBP_RETURN_IF_ERROR(model::RunSeeded("temporal", temporal_options.init().seed(), [&]() -> Status {
    TBP_ASSIGN_OR_RETURN(m.temporal, stages::CreateTemporalModel(temporal_options));
    return OkStatus();
  }));
  m.temporal->module()->eval();
  m.resnet = dynamic_cast<model::ResNetFpnImpl*>(backbone.get());
  m.posesync = dynamic_cast<model::PoseSyncEncoderImpl*>(encoder.get());
  m.hd = dynamic_cast<model::HdMapHeadImpl*>(map_head.get());
  m.bev_heads = dynamic_cast<model::BevHeadsImpl*>(heads.get());
  TBP_RET_CHECK(m.resnet && m.posesync && m.hd && m.bev_heads,
                "the graph is not the paper TBP-Former (ResNet-FPN backbone, "
                "PoseSync encoder, HD-map head, heads)");
  m.future = temporal_options.future_frames();
  return m;
}

// Backbone, one camera image.
PartCheck CheckBackbone(const PaperParts& m, const std::pair<int64_t, int64_t>& image_size) {
  PartCheck c{"backbone", "one camera image"};
  const torch::Tensor image = torch::randn({1, 3, image_size.first, image_size.second});
  MacCounter counter;
  c.reference_s = Seconds([&] { m.resnet->forward(image); });
  c.gmac = counter.macs() / 1e9;
  return c;
}

// PoseSync, one frame: a camera sees a pillar with probability 1/4 (1.5 cameras on average).
PartCheck CheckPoseSync(const PaperParts& m, const std::pair<int64_t, int64_t>& image_size) {
  model::PoseSyncEncoderImpl* posesync = m.posesync;
  const model::PoseSyncEncoderConfig& pc = posesync->config();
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
  return c;
}

// HD-map head, one sample; its map features feed the temporal check.
PartCheck CheckMapHead(const PaperParts& m, const torch::Tensor& bev_seq, torch::Tensor* map_feat) {
  PartCheck c{"map_head", "one sample"};
  MacCounter counter;
  c.reference_s = Seconds([&] { *map_feat = m.hd->forward(bev_seq.select(1, 2)).map_feat; });
  c.gmac = counter.macs() / 1e9;
  return c;
}

// The temporal model, one sample; its reference states feed the heads' check.
PartCheck CheckTemporal(const PaperParts& m, const torch::Tensor& bev_seq, const torch::Tensor& map_feat,
                        torch::Tensor* states) {
  model::TemporalModel* temporal = m.temporal.get();
  PartCheck c{"temporal", "one sample"};
  torch::Tensor fused;
  temporal->Forward(bev_seq, map_feat);  // warm-up
  c.fused_s = Seconds([&] { fused = temporal->Forward(bev_seq, map_feat); });
  const auto set_fused = [&](bool on) {
    for (const auto& module : temporal->module()->modules()) {
      if (auto* block = dynamic_cast<plugins::stpt::SwinBlockImpl*>(module.get())) block->set_fused_inference(on);
    }
  };
  set_fused(false);
  {
    MacCounter counter;
    c.reference_s = Seconds([&] { *states = temporal->Forward(bev_seq, map_feat); });
    c.gmac = counter.macs() / 1e9;
  }
  set_fused(true);
  c.max_abs_diff = MaxAbsDiff(fused, *states);
  c.max_abs = states->abs().max().item<double>();
  return c;
}

// Heads, one sample (T'+1 states): the temporal model's, or random ones of the heads' width.
PartCheck CheckHeads(const PaperParts& m, const torch::Tensor& states) {
  const model::PoseSyncEncoderConfig& pc = m.posesync->config();
  const int64_t state_channels = m.bev_heads->in_channels();
  PartCheck c{"heads", "one sample"};
  const torch::Tensor input = states.defined() && states.size(2) == state_channels
                                  ? states
                                  : torch::randn({1, m.future + 1, state_channels, pc.rows, pc.cols});
  MacCounter counter;
  c.reference_s = Seconds([&] { m.bev_heads->forward(input); });
  c.gmac = counter.macs() / 1e9;
  return c;
}

}  // namespace

StatusOr<std::pair<int64_t, int64_t>> DecodeImageSize(const GraphConfig& config) {
  TBP_ASSIGN_OR_RETURN(const ImageDecodeOptions decode,
                       OptionsOfTheNodeOfType<ImageDecodeOptions>(config, "ImageDecodeNode", kWho));
  return std::pair<int64_t, int64_t>{decode.height(), decode.width()};
}

std::vector<std::pair<int64_t, int64_t>> BackboneLevelSizes(int64_t height, int64_t width, int64_t levels) {
  std::vector<std::pair<int64_t, int64_t>> sizes;
  int64_t h = height / 8, w = width / 8;
  for (int64_t l = 0; l < levels; ++l, h = (h + 1) / 2, w = (w + 1) / 2) sizes.emplace_back(h, w);
  return sizes;
}

StatusOr<double> BackboneSeconds(const GraphConfig& config, int images, int runs) {
  TBP_ASSIGN_OR_RETURN(std::vector<model::GraphModelPart> parts, model::BuildGraphModel(config));
  TBP_ASSIGN_OR_RETURN(const auto size, DecodeImageSize(config));
  for (const auto& p : parts) {
    auto* resnet = dynamic_cast<model::ResNetFpnImpl*>(p.module.get());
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
  TBP_ASSIGN_OR_RETURN(const PaperParts parts, BuildPaperParts(config));
  torch::NoGradGuard no_grad;
  torch::manual_seed(7);
  // The order of the checks is the order of their random inputs: keep it.
  std::vector<PartCheck> checks;
  checks.push_back(CheckBackbone(parts, image_size));
  checks.push_back(CheckPoseSync(parts, image_size));
  const model::PoseSyncEncoderConfig& pc = parts.posesync->config();
  const torch::Tensor bev_seq = torch::randn({1, 3, pc.cross.embed_dims, pc.rows, pc.cols});
  torch::Tensor map_feat, states;
  checks.push_back(CheckMapHead(parts, bev_seq, &map_feat));
  checks.push_back(CheckTemporal(parts, bev_seq, map_feat, &states));
  checks.push_back(CheckHeads(parts, states));
  return checks;
}

}  // namespace tbp::bench
