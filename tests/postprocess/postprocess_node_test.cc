// PostprocessNode driven directly (OpenContext / ProcessContext) on a hand-built HeadsNode-style
// packet: pass-through of every input tensor and the message, the two added tensors against
// the hand-worked ids, options honoured, and input and option errors.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include "core/registry.h"
#include "proto/frame.pb.h"
#include "stages/postprocess/postprocess_node.h"
#include "tests/lib/checked_process.h"
#include "tests/postprocess/postprocess_test_util.h"

namespace tbp::stages {
namespace {

using eval::testing::Grid;
using eval::testing::ToGrid;

class Driver {
 public:
  explicit Driver(const PostprocessOptions& options) : contract_(PostprocessNode::Contract()), options_(options) {
    OpenContext ctx(name_, &options, &params_);
    open_status_ = node_.Open(ctx);
  }
  const Status& open_status() const { return open_status_; }

  StatusOr<PacketPtr> Process(PacketPtr input) {
    ProcessContext ctx(&name_, &contract_, {std::move(input)}, PacketMeta());
    c10::InferenceMode guard;
    TBP_RETURN_IF_ERROR(tbp::testing::CheckedProcess(node_, ctx, contract_, &options_));
    TBP_RET_CHECK(ctx.emitted().size() == 1 && ctx.emitted()[0].size() == 1, "expected one packet");
    return ctx.emitted()[0][0];
  }

 private:
  std::string name_ = "postprocess_under_test";
  NodeContract contract_;
  RunParams params_;
  PostprocessOptions options_;
  PostprocessNode node_;
  Status open_status_;
};

std::shared_ptr<Packet> HandPacket() {
  const eval::testing::HandCase c = eval::testing::MakeHandCase();
  auto p = std::make_shared<Packet>();
  p->Add("segmentation", c.segmentation, "TCXY");
  p->Add("centerness", c.centerness, "TCXY");
  p->Add("offset", c.offset, "TCXY");
  p->Add("flow", c.flow, "TCXY");
  p->Add("hdmap", torch::rand({2, 4, 6}));
  auto ref = std::make_shared<SampleRef>();
  ref->set_sample_token("tok");
  p->message = ref;
  return p;
}

TEST(PostprocessNode, IsRegisteredAndUnlimited) {
  ASSERT_NE(NodeRegistry::Global().Find("PostprocessNode"), nullptr);
  const NodeContract contract = PostprocessNode::Contract();
  EXPECT_EQ(contract.max_concurrency(), NodeContract::kUnlimited);
  EXPECT_EQ(contract.options_type(), "tbp.PostprocessOptions");
  ASSERT_EQ(contract.inputs().size(), 1u);
  EXPECT_EQ(contract.inputs()[0].tag, "OUTPUTS");
  ASSERT_EQ(contract.outputs().size(), 1u);
  EXPECT_EQ(contract.outputs()[0].tag, "INSTANCES");
}

TEST(PostprocessNode, AddsInstanceAndArgmaxAndPassesEverythingOn) {
  Driver driver{PostprocessOptions()};
  ASSERT_TRUE(driver.open_status().ok()) << driver.open_status();
  const std::shared_ptr<Packet> in = HandPacket();
  auto out = driver.Process(in);
  ASSERT_TRUE(out.ok()) << out.status();
  const Packet& p = **out;
  EXPECT_EQ(p.message.get(), in->message.get());

  std::vector<std::string> names;
  for (const NamedTensor& t : p.tensors) names.push_back(t.spec.name());
  EXPECT_EQ(names, (std::vector<std::string>{"segmentation", "centerness", "offset", "flow", "hdmap", "instance",
                                             "segmentation_argmax"}));
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(p.tensors[i].tensor.is_same(in->tensors[i].tensor)) << names[i];

  const at::Tensor instance = *p.Get("instance");
  ASSERT_EQ(instance.sizes(), at::IntArrayRef({2, 4, 6}));
  EXPECT_EQ(instance.scalar_type(), at::kInt);
  EXPECT_EQ(ToGrid(instance[0]), eval::testing::HandCaseInstance(0));
  EXPECT_EQ(ToGrid(instance[1]), eval::testing::HandCaseInstance(1));
  const at::Tensor argmax = *p.Get("segmentation_argmax");
  ASSERT_EQ(argmax.sizes(), at::IntArrayRef({2, 4, 6}));
  EXPECT_EQ(argmax.scalar_type(), at::kByte);
  EXPECT_EQ(ToGrid(argmax[1]), (Grid{{0, 0, 0, 0, 0, 1}, {0, 0, 1, 1, 0, 0}, {0, 0, 1, 1, 0, 0}, {0, 0, 0, 0, 0, 0}}));
}

TEST(PostprocessNode, HonoursOptions) {
  // Threshold 0.85: t1's centres (0.8, 0.7) are gone, so t1 is all background.
  PostprocessOptions options;
  options.set_centre_threshold(0.85f);
  Driver driver{options};
  ASSERT_TRUE(driver.open_status().ok()) << driver.open_status();
  auto out = driver.Process(HandPacket());
  ASSERT_TRUE(out.ok()) << out.status();
  const at::Tensor instance = *(*out)->Get("instance");
  EXPECT_EQ(ToGrid(instance[0]), eval::testing::HandCaseInstance(0));
  EXPECT_EQ(instance[1].count_nonzero().item<int64_t>(), 0);
}

TEST(PostprocessNode, RejectsBadInputsAndOptions) {
  Driver driver{PostprocessOptions()};
  ASSERT_TRUE(driver.open_status().ok());

  auto no_flow = HandPacket();
  no_flow->tensors.erase(no_flow->tensors.begin() + 3);
  auto r1 = driver.Process(no_flow);
  ASSERT_FALSE(r1.ok());
  EXPECT_NE(r1.status().message().find("flow"), std::string::npos) << r1.status();

  auto bad_shape = HandPacket();
  bad_shape->tensors[2].tensor = torch::zeros({2, 2, 4, 5});
  auto r2 = driver.Process(bad_shape);
  ASSERT_FALSE(r2.ok());
  EXPECT_NE(r2.status().message().find("offset"), std::string::npos) << r2.status();

  auto clash = HandPacket();
  clash->Add("instance", torch::zeros({2, 4, 6}, torch::kInt));
  auto r3 = driver.Process(clash);
  ASSERT_FALSE(r3.ok());
  EXPECT_NE(r3.status().message().find("instance"), std::string::npos) << r3.status();

  PostprocessOptions even;
  even.set_nms_kernel(2);
  EXPECT_FALSE(Driver{even}.open_status().ok());
}

}  // namespace
}  // namespace tbp::stages
