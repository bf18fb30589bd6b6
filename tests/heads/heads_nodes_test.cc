// MapHeadNode and HeadsNode driven directly (OpenContext / ProcessContext): outputs against
// the registered model part built independently with the same seed, output semantics
// (softmax, sigmoid, present frame only), checkpoint loading, and input errors.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <filesystem>

#include "core/registry.h"
#include "model/checkpoint.h"
#include "model/heads/bev_decoder.h"
#include "model/model_part.h"
#include "proto/packet.pb.h"
#include "stages/heads/heads_node.h"
#include "stages/heads/map_head_node.h"
#include "tests/lib/checked_process.h"

namespace tbp::stages {
namespace {

// One node, opened with `options`, processing one bundle at a time as the runtime would
// (inside InferenceMode).
template <typename NodeT>
class Driver {
 public:
  explicit Driver(const google::protobuf::Message& options, RunParams params = {})
      : contract_(NodeT::Contract()), params_(std::move(params)), options_(options.New()) {
    options_->CopyFrom(options);
    OpenContext ctx(name_, &options, &params_);
    c10::InferenceMode guard;
    open_status_ = node_.Open(ctx);
  }
  const Status& open_status() const { return open_status_; }

  // The single packet emitted on the single output, or the error.
  StatusOr<PacketPtr> Process(std::vector<PacketPtr> inputs) {
    ProcessContext ctx(&name_, &contract_, std::move(inputs), PacketMeta());
    c10::InferenceMode guard;
    TBP_RETURN_IF_ERROR(tbp::testing::CheckedProcess(node_, ctx, contract_, options_.get()));
    TBP_RET_CHECK(ctx.emitted().size() == 1 && ctx.emitted()[0].size() == 1, "expected one packet");
    return ctx.emitted()[0][0];
  }

 private:
  std::string name_ = "node_under_test";
  NodeContract contract_;
  RunParams params_;
  std::unique_ptr<google::protobuf::Message> options_;
  NodeT node_;
  Status open_status_;
};

PacketPtr MakePacket(std::vector<std::pair<std::string, torch::Tensor>> tensors,
                     std::shared_ptr<const google::protobuf::Message> message = nullptr) {
  auto p = std::make_shared<Packet>();
  for (auto& [name, t] : tensors) p->Add(name, t);
  p->message = std::move(message);
  return p;
}

// The part as a whole-model tool would build it: same registry entry, options and seed.
template <typename ModuleT>
std::shared_ptr<ModuleT> IndependentPart(const std::string& node_type, const google::protobuf::Message& options,
                                         int64_t seed) {
  const model::ModelPartInfo* info = model::ModelPartRegistry::Global().Find(node_type);
  EXPECT_NE(info, nullptr) << node_type;
  if (!info) return nullptr;
  auto built = model::BuildSeededPart(*info, options, seed);
  EXPECT_TRUE(built.ok()) << built.status();
  auto module = std::dynamic_pointer_cast<ModuleT>(*built);
  module->eval();
  return module;
}

MapHeadOptions SmallMapOptions() {
  MapHeadOptions o;
  o.set_in_channels(4);
  o.set_channels(3);
  o.set_classes(2);
  o.mutable_init()->set_seed(7);
  return o;
}

HeadsOptions SmallHeadsOptions(HeadsOptions::Kind kind) {
  HeadsOptions o;
  o.set_kind(kind);
  o.set_in_channels(4);
  o.set_hidden(3);
  o.mutable_init()->set_seed(9);
  return o;
}

torch::Tensor Get(const PacketPtr& p, const std::string& name) {
  const NamedTensor* t = p->Find(name);
  EXPECT_NE(t, nullptr) << name;
  return t ? t->tensor : torch::Tensor();
}

TEST(HeadNodesTest, RegisteredWithContractsAndModelParts) {
  for (const char* type : {"MapHeadNode", "HeadsNode"}) {
    EXPECT_NE(NodeRegistry::Global().Find(type), nullptr) << type;
  }
  ASSERT_NE(model::ModelPartRegistry::Global().Find("MapHeadNode"), nullptr);
  EXPECT_EQ(model::ModelPartRegistry::Global().Find("MapHeadNode")->part, "map_head");
  ASSERT_NE(model::ModelPartRegistry::Global().Find("HeadsNode"), nullptr);
  EXPECT_EQ(model::ModelPartRegistry::Global().Find("HeadsNode")->part, "heads");
  const NodeContract heads = HeadsNode::Contract();
  EXPECT_EQ(heads.InputIndex("STATES"), 0);
  EXPECT_EQ(heads.InputIndex("MAP"), 1);
  EXPECT_EQ(heads.OutputIndex("OUTPUTS"), 0);
  EXPECT_EQ(heads.max_concurrency(), NodeContract::kUnlimited);
  EXPECT_EQ(heads.options_type(), "tbp.HeadsOptions");
  const NodeContract map = MapHeadNode::Contract();
  EXPECT_EQ(map.InputIndex("BEV"), 0);
  EXPECT_EQ(map.OutputIndex("MAP"), 0);
  EXPECT_EQ(map.max_concurrency(), NodeContract::kUnlimited);
  EXPECT_EQ(map.options_type(), "tbp.MapHeadOptions");
}

TEST(MapHeadNodeTest, UsesThePresentFrameAndEmitsSigmoidProbabilities) {
  const MapHeadOptions options = SmallMapOptions();
  Driver<MapHeadNode> node(options);
  ASSERT_TRUE(node.open_status().ok()) << node.open_status();
  torch::manual_seed(1);
  const torch::Tensor bev = torch::randn({3, 4, 6, 5});
  auto message = std::make_shared<PacketMeta>();
  message->set_sample_token("s1");
  auto out = node.Process({MakePacket({{"bev", bev}}, message)});
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ((*out)->message.get(), message.get()) << "the SampleRef rides along";
  const torch::Tensor feat = Get(*out, "map_feat"), hdmap = Get(*out, "hdmap");
  EXPECT_EQ(feat.sizes().vec(), (std::vector<int64_t>{3, 6, 5}));
  ASSERT_EQ(hdmap.sizes().vec(), (std::vector<int64_t>{2, 6, 5}));
  EXPECT_GT(hdmap.min().item<float>(), 0.0f);
  EXPECT_LT(hdmap.max().item<float>(), 1.0f);

  auto head = IndependentPart<model::HdMapHeadImpl>("MapHeadNode", options, 7);
  torch::NoGradGuard no_grad;
  const model::HdMapOutputs ref = head->forward(bev[2].unsqueeze(0));
  EXPECT_TRUE(torch::allclose(feat, ref.map_feat[0], 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(hdmap, torch::sigmoid(ref.logits[0]), 1e-5, 1e-6));
  EXPECT_GT(feat.abs().sum().item<float>(), 0.0f);

  // Past frames do not matter; the present does.
  torch::Tensor past_changed = bev.clone();
  past_changed.slice(0, 0, 2).normal_();
  auto same = node.Process({MakePacket({{"bev", past_changed}})});
  ASSERT_TRUE(same.ok()) << same.status();
  EXPECT_TRUE(torch::equal(Get(*same, "hdmap"), hdmap));
  torch::Tensor present_changed = bev.clone();
  present_changed[2].normal_();
  auto other = node.Process({MakePacket({{"bev", present_changed}})});
  ASSERT_TRUE(other.ok());
  EXPECT_FALSE(torch::allclose(Get(*other, "hdmap"), hdmap));
}

TEST(MapHeadNodeTest, BadInputsNameTheTensorAndShapes) {
  Driver<MapHeadNode> node(SmallMapOptions());
  ASSERT_TRUE(node.open_status().ok());
  auto missing = node.Process({MakePacket({{"bev_seq", torch::zeros({3, 4, 6, 5})}})});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("no tensor 'bev'"), std::string::npos) << missing.status();
  EXPECT_NE(missing.status().message().find("input BEV"), std::string::npos) << missing.status();

  auto channels = node.Process({MakePacket({{"bev", torch::zeros({3, 5, 6, 5})}})});
  ASSERT_FALSE(channels.ok());
  EXPECT_NE(channels.status().message().find("'bev' must be float32 [T+1, 4, X, Y], got Float [3, 5, 6, 5]"),
            std::string::npos)
      << channels.status();

  auto rank = node.Process({MakePacket({{"bev", torch::zeros({4, 6, 5})}})});
  ASSERT_FALSE(rank.ok());
  EXPECT_NE(rank.status().message().find("[4, 6, 5]"), std::string::npos) << rank.status();

  auto dtype = node.Process({MakePacket({{"bev", torch::zeros({3, 4, 6, 5}, torch::kDouble)}})});
  ASSERT_FALSE(dtype.ok());
  EXPECT_NE(dtype.status().message().find("got Double"), std::string::npos) << dtype.status();
}

TEST(MapHeadNodeTest, LoadsItsPartFromTheRunCheckpoint) {
  // A checkpoint made from other weights (another seed): the node must use those.
  const MapHeadOptions options = SmallMapOptions();
  auto source = IndependentPart<model::HdMapHeadImpl>("MapHeadNode", options, 1234);
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "heads_map_ckpt.pt").string();
  ASSERT_TRUE(model::WriteCheckpoint(path, {{"map_head", source.get()}}).ok());
  RunParams params;
  params.values["checkpoint"] = path;
  Driver<MapHeadNode> node(options, params);
  ASSERT_TRUE(node.open_status().ok()) << node.open_status();
  const torch::Tensor bev = torch::randn({2, 4, 3, 3});
  auto out = node.Process({MakePacket({{"bev", bev}})});
  ASSERT_TRUE(out.ok()) << out.status();
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(
      torch::allclose(Get(*out, "hdmap"), torch::sigmoid(source->forward(bev[1].unsqueeze(0)).logits[0]), 1e-5, 1e-6));
  std::filesystem::remove(path);
}

void ExpectHeadOutputs(HeadsOptions::Kind kind) {
  const HeadsOptions options = SmallHeadsOptions(kind);
  Driver<HeadsNode> node(options);
  ASSERT_TRUE(node.open_status().ok()) << node.open_status();
  torch::manual_seed(2);
  const torch::Tensor states = torch::randn({3, 4, 6, 5});
  const torch::Tensor hdmap = torch::rand({2, 6, 5});
  auto message = std::make_shared<PacketMeta>();
  auto out = node.Process({MakePacket({{"states", states}}, message), MakePacket({{"hdmap", hdmap}})});
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ((*out)->message.get(), message.get());

  const torch::Tensor seg = Get(*out, "segmentation"), center = Get(*out, "centerness");
  const torch::Tensor offset = Get(*out, "offset"), flow = Get(*out, "flow"), map = Get(*out, "hdmap");
  ASSERT_EQ(seg.sizes().vec(), (std::vector<int64_t>{3, 2, 6, 5}));
  ASSERT_EQ(center.sizes().vec(), (std::vector<int64_t>{3, 1, 6, 5}));
  ASSERT_EQ(offset.sizes().vec(), (std::vector<int64_t>{3, 2, 6, 5}));
  ASSERT_EQ(flow.sizes().vec(), (std::vector<int64_t>{3, 2, 6, 5}));
  EXPECT_EQ(map.data_ptr(), hdmap.data_ptr()) << "hdmap is forwarded, not recomputed";

  // Semantics: class probabilities sum to 1 and lie in (0, 1); centerness is a probability.
  EXPECT_TRUE(torch::allclose(seg.sum(1), torch::ones({3, 6, 5}), 1e-5, 1e-6));
  EXPECT_GT(seg.min().item<float>(), 0.0f);
  EXPECT_LT(seg.max().item<float>(), 1.0f);
  EXPECT_GT(center.min().item<float>(), 0.0f);
  EXPECT_LT(center.max().item<float>(), 1.0f);

  // Values: the independently built part, per state; softmax / sigmoid written out by hand.
  auto heads = IndependentPart<model::BevHeadsImpl>("HeadsNode", options, 9);
  torch::NoGradGuard no_grad;
  for (int64_t t = 0; t < 3; ++t) {
    const model::BevHeadOutputs ref = heads->ForwardStates(states[t].unsqueeze(0));
    const torch::Tensor l = ref.segmentation[0];
    const torch::Tensor p1 = 1.0 / (1.0 + torch::exp(l[0] - l[1]));  // 2-class softmax
    EXPECT_TRUE(torch::allclose(seg[t][1], p1, 1e-5, 1e-6)) << t;
    EXPECT_TRUE(torch::allclose(seg[t][0], 1.0 - p1, 1e-5, 1e-6)) << t;
    EXPECT_TRUE(torch::allclose(center[t], 1.0 / (1.0 + torch::exp(-ref.centerness[0])), 1e-5, 1e-6)) << t;
    EXPECT_TRUE(torch::allclose(offset[t], ref.offset[0], 1e-5, 1e-6)) << t;
    EXPECT_TRUE(torch::allclose(flow[t], ref.flow[0], 1e-5, 1e-6)) << t;
  }
}

TEST(HeadsNodeTest, TinyOutputsAreProbabilitiesAndRawRegressions) { ExpectHeadOutputs(HeadsOptions::TINY); }
TEST(HeadsNodeTest, FieryOutputsAreProbabilitiesAndRawRegressions) { ExpectHeadOutputs(HeadsOptions::FIERY); }

TEST(HeadsNodeTest, CopyPresentRepeatsTheNormalPresentFrameWithZeroFlow) {
  HeadsOptions options = SmallHeadsOptions(HeadsOptions::TINY);
  Driver<HeadsNode> normal(options);
  options.set_copy_present(true);
  Driver<HeadsNode> copy(options);
  ASSERT_TRUE(normal.open_status().ok() && copy.open_status().ok());
  torch::manual_seed(4);
  const torch::Tensor states = torch::randn({3, 4, 6, 5});
  const torch::Tensor hdmap = torch::rand({2, 6, 5});
  auto a = normal.Process({MakePacket({{"states", states}}), MakePacket({{"hdmap", hdmap}})});
  auto b = copy.Process({MakePacket({{"states", states}}), MakePacket({{"hdmap", hdmap}})});
  ASSERT_TRUE(a.ok() && b.ok());
  for (const char* name : {"segmentation", "centerness", "offset"}) {
    const torch::Tensor present = Get(*a, name)[0];
    // Equal up to the last bits: LibTorch 2.x's vectorised softmax and sigmoid round a value by
    // where it falls in the tensor (vector body or scalar tail), and the copy moves frame 0's.
    for (int64_t t = 0; t < 3; ++t) {
      EXPECT_TRUE(torch::allclose(Get(*b, name)[t], present, /*rtol=*/0, /*atol=*/1e-6)) << name << " frame " << t;
    }
  }
  EXPECT_FALSE(torch::equal(Get(*a, "segmentation")[1], Get(*a, "segmentation")[0])) << "the normal future differs";
  EXPECT_EQ(Get(*b, "flow").abs().max().item<float>(), 0.0f);
  EXPECT_EQ(Get(*b, "flow").sizes(), Get(*a, "flow").sizes());
}

TEST(HeadsNodeTest, BadInputsNameTheTensorAndShapes) {
  Driver<HeadsNode> node(SmallHeadsOptions(HeadsOptions::TINY));
  ASSERT_TRUE(node.open_status().ok());
  const PacketPtr map = MakePacket({{"hdmap", torch::rand({2, 6, 5})}});

  auto missing = node.Process({MakePacket({{"bev", torch::zeros({3, 4, 6, 5})}}), map});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("input STATES"), std::string::npos) << missing.status();
  EXPECT_NE(missing.status().message().find("no tensor 'states' (has: bev)"), std::string::npos) << missing.status();

  auto channels = node.Process({MakePacket({{"states", torch::zeros({3, 8, 6, 5})}}), map});
  ASSERT_FALSE(channels.ok());
  EXPECT_NE(channels.status().message().find("'states' must be float32 [T'+1, 4, X, Y], got Float [3, 8, 6, 5]"),
            std::string::npos)
      << channels.status();

  auto grid = node.Process({MakePacket({{"states", torch::zeros({3, 4, 7, 5})}}), map});
  ASSERT_FALSE(grid.ok());
  EXPECT_NE(grid.status().message().find("'hdmap' must be float32 [n_map, 7, 5], got Float [2, 6, 5]"),
            std::string::npos)
      << grid.status();

  auto no_map = node.Process({MakePacket({{"states", torch::zeros({3, 4, 6, 5})}}), MakePacket({})});
  ASSERT_FALSE(no_map.ok());
  EXPECT_NE(no_map.status().message().find("input MAP"), std::string::npos) << no_map.status();
  EXPECT_NE(no_map.status().message().find("'hdmap'"), std::string::npos) << no_map.status();
}

TEST(HeadsNodeTest, BadOptionsFailOpen) {
  HeadsOptions options;
  options.set_in_channels(0);
  Driver<HeadsNode> node(options);
  EXPECT_FALSE(node.open_status().ok());
  EXPECT_NE(node.open_status().message().find("in_channels must be positive"), std::string::npos) << node.open_status();
}

}  // namespace
}  // namespace tbp::stages
