// GatherNode stacks a fan-out's parts into one tensor per name, and names the new axis N in the
// layout where stack_dim put it.
#include "stages/common/gather_node.h"

#include <gtest/gtest.h>

#include <ATen/ATen.h>

namespace tbp::stages {
namespace {

struct Stacked {
  std::vector<int64_t> shape;
  std::string layout;
  float value_of_part_2 = -1;  // at index 0 of every other axis
};

Stacked GatherThreeParts(int stack_dim) {
  GatherOptions options;
  options.set_stack_dim(stack_dim);
  RunParams params;
  GatherNode node;
  OpenContext open("gather", &options, &params);
  EXPECT_TRUE(node.Open(open).ok());
  std::vector<PacketPtr> parts;
  for (int k = 0; k < 3; ++k) {
    auto part = std::make_shared<Packet>();
    part->meta.set_part(k);
    part->meta.set_num_parts(3);
    part->Add("x", at::full({2, 4}, static_cast<float>(k)), "XY");
    parts.push_back(part);
  }
  const std::string name = "gather";
  const NodeContract contract = GatherNode::Contract();
  ProcessContext ctx(&name, &contract, std::vector<std::vector<PacketPtr>>{parts}, PacketMeta());
  const Status s = node.Process(ctx);
  EXPECT_TRUE(s.ok()) << s;
  if (!s.ok()) return {};
  const NamedTensor& x = ctx.emitted()[0][0]->tensors.at(0);
  const int64_t axis = stack_dim < 0 ? stack_dim + 3 : stack_dim;
  return {x.tensor.sizes().vec(), x.spec.layout(), x.tensor.select(axis, 2).flatten()[0].item<float>()};
}

TEST(GatherNodeTest, TheNewAxisIsNamedNWhereTheTensorsAreStacked) {
  const Stacked first = GatherThreeParts(0);
  EXPECT_EQ(first.shape, (std::vector<int64_t>{3, 2, 4}));
  EXPECT_EQ(first.layout, "NXY");
  EXPECT_EQ(first.value_of_part_2, 2);
  const Stacked middle = GatherThreeParts(1);
  EXPECT_EQ(middle.shape, (std::vector<int64_t>{2, 3, 4}));
  EXPECT_EQ(middle.layout, "XNY");
  EXPECT_EQ(middle.value_of_part_2, 2);
  const Stacked last = GatherThreeParts(-1);
  EXPECT_EQ(last.shape, (std::vector<int64_t>{2, 4, 3}));
  EXPECT_EQ(last.layout, "XYN");
  EXPECT_EQ(last.value_of_part_2, 2);
}

}  // namespace
}  // namespace tbp::stages
