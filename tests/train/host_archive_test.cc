// The trainer's archives as host tensors (train/host_archive.h), on the CPU: the walk a GPU run
// saves its modules with writes what Module::save writes (it reads back into a fresh module
// as Module::save's archive does), and on host tensors the savers are LibTorch's own, byte for
// byte, with the optimiser's state left as it was.
#include "train/host_archive.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <sstream>
#include <string>

namespace tbp::train {
namespace {

// Children, parameters, buffers (batch norm's), a parameter that does not train.
torch::nn::Sequential SmallModel(int64_t seed) {
  torch::manual_seed(seed);
  torch::nn::Sequential model(torch::nn::Conv2d(3, 4, 3), torch::nn::BatchNorm2d(4), torch::nn::ReLU(),
                              torch::nn::Flatten(), torch::nn::Linear(36, 2));
  model[0]->named_parameters()["bias"].set_requires_grad(false);
  return model;
}

std::string Bytes(torch::serialize::OutputArchive& archive) {
  std::ostringstream out;
  archive.save_to(out);
  return out.str();
}

// Loads `bytes` into a model seeded differently and says whether it now equals `expected`.
void ExpectLoadsAs(const std::string& bytes, const torch::nn::Sequential& expected) {
  torch::nn::Sequential loaded = SmallModel(/*seed=*/99);
  torch::serialize::InputArchive archive;
  LoadArchiveOnto(archive, bytes.data(), bytes.size(), c10::Device(c10::DeviceType::CPU));
  loaded->load(archive);
  const auto want = expected->named_parameters(), got = loaded->named_parameters();
  ASSERT_EQ(want.size(), got.size());
  for (const auto& p : want) {
    EXPECT_TRUE(torch::equal(p.value(), got[p.key()])) << p.key();
    EXPECT_EQ(p.value().requires_grad(), got[p.key()].requires_grad()) << p.key();
  }
  const auto want_buffers = expected->named_buffers(), got_buffers = loaded->named_buffers();
  ASSERT_EQ(want_buffers.size(), 3u);
  for (const auto& b : want_buffers) EXPECT_TRUE(torch::equal(b.value(), got_buffers[b.key()])) << b.key();
}

TEST(HostArchiveTest, TheHostCopyWalkReadsBackAsModuleSavesArchive) {
  const torch::nn::Sequential model = SmallModel(/*seed=*/1);
  torch::serialize::OutputArchive stock, walked;
  model->save(stock);
  WriteModuleAsHostCopies(*model, walked);
  // The same records; the bytes may differ in the pickler's memo marks alone (it memoises a
  // tensor that something else holds too: the module's own, not a fresh copy).
  ExpectLoadsAs(Bytes(stock), model);
  ExpectLoadsAs(Bytes(walked), model);
}

TEST(HostArchiveTest, OnTheHostTheModuleIsSavedByModuleSave) {
  const torch::nn::Sequential model = SmallModel(/*seed=*/2);
  torch::serialize::OutputArchive stock, ours;
  model->save(stock);
  SaveModuleOnHost(*model, ours);
  EXPECT_EQ(Bytes(stock), Bytes(ours));
}

TEST(HostArchiveTest, OnTheHostTheOptimizerIsSavedByItsOwnSaveAndKeepsItsState) {
  torch::nn::Sequential model = SmallModel(/*seed=*/3);
  torch::optim::AdamW optimizer(model->parameters(), torch::optim::AdamWOptions(1e-3));
  model->forward(torch::randn({2, 3, 5, 5})).sum().backward();
  optimizer.step();
  ASSERT_FALSE(optimizer.state().empty());
  std::vector<torch::Tensor> before;
  for (const auto& [key, state] : optimizer.state())
    before.push_back(static_cast<torch::optim::AdamWParamState&>(*state).exp_avg());
  torch::serialize::OutputArchive stock, ours;
  optimizer.save(stock);
  SaveOptimizerOnHost(optimizer, ours);
  EXPECT_EQ(Bytes(stock), Bytes(ours));
  size_t i = 0;
  for (const auto& [key, state] : optimizer.state()) {
    EXPECT_TRUE(static_cast<torch::optim::AdamWParamState&>(*state).exp_avg().is_same(before[i++]));
  }
}

}  // namespace
}  // namespace tbp::train
