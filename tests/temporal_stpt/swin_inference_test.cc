// SwinBlockInference (the Swin blocks' eval-mode path) against the blocks' own forward: encoder
// and decoder blocks, plain and shifted windows, maps that need padding or have one window per
// axis, R query maps per memory map, and the whole STPT at the paper's widths on a small grid.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "plugins/temporal_stpt/stpt.h"
#include "plugins/temporal_stpt/swin.h"
#include "plugins/temporal_stpt/swin_inference.h"

namespace tbp::plugins::stpt {
namespace {

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a - b).abs().max().item<double>();
}

// Parameters moved off their initial values (LayerNorms start at 1 and 0, which hides
// mistakes in which norm is applied where).
void Perturb(torch::nn::Module& m, uint64_t seed) {
  torch::manual_seed(seed);
  torch::NoGradGuard no_grad;
  for (auto& p : m.parameters()) p.add_(torch::randn_like(p) * 0.1);
}

struct BlockCase {
  int64_t size_h, size_w, shift;
  int64_t batch, memory_batch;  // memory_batch 0: an encoder block
};

TEST(SwinBlockInference, EqualsTheBlockOnEveryGeometry) {
  const std::vector<BlockCase> cases = {
      {8, 8, 0, 2, 0}, {8, 8, 2, 2, 0},   {13, 11, 2, 1, 0}, {7, 7, 0, 1, 0}, {3, 5, 2, 1, 0},
      {8, 8, 2, 5, 1}, {13, 13, 0, 5, 1}, {13, 13, 2, 6, 2}, {4, 4, 2, 3, 3},
  };
  for (const BlockCase& c : cases) {
    SwinBlockOptions o;
    o.dim = 48;
    o.heads = 3;
    o.window = 4;
    o.shift = c.shift;
    o.cross_attention = c.memory_batch > 0;
    torch::manual_seed(1);
    SwinBlock block(o);
    Perturb(*block, 2);
    block->eval();
    const torch::Tensor x = torch::randn({c.batch, c.size_h, c.size_w, o.dim});
    const torch::Tensor memory =
        c.memory_batch > 0 ? torch::randn({c.memory_batch, c.size_h, c.size_w, o.dim}) : torch::Tensor();
    const WindowGeometry g = MakeWindowGeometry(c.size_h, c.size_w, o.window, o.shift);
    torch::NoGradGuard no_grad;
    const torch::Tensor fused = SwinBlockInference(*block, x, g, memory);
    block->set_fused_inference(false);
    const torch::Tensor reference = block->forward(x, g, memory);
    EXPECT_LT(MaxAbsDiff(fused, reference), 2e-5)
        << c.size_h << "x" << c.size_w << " shift " << c.shift << " batch " << c.batch << " memory " << c.memory_batch;
    // The block's own forward takes the fused path in eval mode without autograd.
    block->set_fused_inference(true);
    EXPECT_TRUE(torch::equal(block->forward(x, g, memory), fused));
  }
}

TEST(SwinBlockInference, ANonContiguousInputIsRead) {
  SwinBlockOptions o;
  o.dim = 16;
  o.heads = 2;
  torch::manual_seed(3);
  SwinBlock block(o);
  block->eval();
  const torch::Tensor nchw = torch::randn({2, o.dim, 9, 6});
  const torch::Tensor x = nchw.permute({0, 2, 3, 1});  // as the STPT hands its conv outputs over
  const WindowGeometry g = MakeWindowGeometry(9, 6, 4, 0);
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(SwinBlockInference(*block, x, g, {}), SwinBlockInference(*block, x.contiguous(), g, {})));
}

// The whole STPT at the paper's widths (dims 64..512, heads 2..16) on a 24 x 20 grid: the
// fused blocks and the modules give the same states.
TEST(SwinBlockInference, PaperStptEqualsTheModules) {
  StptOptions o;
  for (int d : {64, 128, 256, 512}) o.add_dims(d);
  for (int h : {2, 4, 8, 16}) o.add_heads(h);
  o.set_decoder_time_embedding(true);
  model::TemporalShape shape;
  shape.bev_channels = 32;
  shape.map_channels = 16;
  shape.state_channels = 64;
  shape.rows = 24;
  shape.cols = 20;
  StatusOr<StptConfig> config = StptConfigFromOptions(o, shape);
  ASSERT_TRUE(config.ok()) << config.status().message();
  torch::manual_seed(4);
  StptModel model(*config);
  Perturb(*model, 5);
  model->eval();
  const torch::Tensor bev = torch::randn({1, 3, 32, 24, 20}), map = torch::randn({1, 16, 24, 20});
  torch::NoGradGuard no_grad;
  const torch::Tensor fused = model->forward(bev, map);
  for (const auto& m : model->modules()) {
    if (auto* block = dynamic_cast<SwinBlockImpl*>(m.get())) block->set_fused_inference(false);
  }
  const torch::Tensor reference = model->forward(bev, map);
  EXPECT_EQ(fused.sizes(), torch::IntArrayRef({1, 5, 64, 24, 20}));
  EXPECT_GT(reference.abs().max().item<double>(), 0.1);
  EXPECT_LT(MaxAbsDiff(fused, reference), 1e-4 * reference.abs().max().item<double>());
}

}  // namespace
}  // namespace tbp::plugins::stpt
