// The training protocol's constants: FIERY's loss settings and BEVFormer's optimiser, as the
// defaults of tbp train's options, and the loss terms of a batch computed with them (the loss
// formulas themselves are checked by hand in tests/train/losses_test.cc).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <vector>

#include "train/train_options.pb.h"
#include "train/trainer.h"

namespace tbp::train {
namespace {

// FIERY's losses: segmentation class weights [1, 2] (background, vehicle), top-k of 25 % of the
// pixels per sample and frame, future discount 0.95 per frame, learned uncertainty weighting of
// the four terms. The HD-map term (TBP-Former's addition) has weight 1.
TEST(TrainingConstants, LossDefaultsAreFieryS) {
  const LossOptions& loss = LossOptions::default_instance();
  EXPECT_EQ(SegmentationClassWeights(loss), (std::vector<double>{1.0, 2.0}));
  EXPECT_DOUBLE_EQ(loss.top_k_ratio(), 0.25);
  EXPECT_DOUBLE_EQ(loss.future_discount(), 0.95);
  EXPECT_TRUE(loss.uncertainty_weighting());
  EXPECT_DOUBLE_EQ(loss.hdmap_weight(), 1.0);
}

// TBP-Former trains with BEVFormer's optimiser: AdamW at 2e-4, weight decay 0.01, the image
// backbone at a tenth of the learning rate, cosine decay to 1e-3 of the rate, gradients clipped
// at a norm of 35.
TEST(TrainingConstants, OptimiserDefaultsAreBevFormerS) {
  const OptimizerOptions& o = OptimizerOptions::default_instance();
  EXPECT_DOUBLE_EQ(o.learning_rate(), 2e-4);
  EXPECT_DOUBLE_EQ(o.weight_decay(), 0.01);
  EXPECT_DOUBLE_EQ(o.backbone_lr_multiplier(), 0.1);
  EXPECT_DOUBLE_EQ(o.grad_clip_norm(), 35.0);
  EXPECT_DOUBLE_EQ(o.min_lr_ratio(), 1e-3);
  EXPECT_DOUBLE_EQ(o.beta1(), 0.9);
  EXPECT_DOUBLE_EQ(o.beta2(), 0.999);
}

// A batch's loss terms with the default options are the loss functions called with FIERY's
// constants written out, the centre term on the sigmoid of the head's logits.
TEST(TrainingConstants, LossTermsOfABatchUseTheDefaults) {
  torch::manual_seed(7);
  const int64_t b = 1, s = 5, x = 8, y = 8;
  ModelOutputs out;
  out.heads.segmentation = torch::randn({b, s, 2, x, y});
  out.heads.centerness = torch::randn({b, s, 1, x, y});
  out.heads.offset = torch::randn({b, s, 2, x, y});
  out.heads.flow = torch::randn({b, s, 2, x, y});
  out.hdmap_logits = torch::randn({b, 2, x, y});
  Batch batch;
  batch.segmentation = torch::randint(0, 2, {b, s, x, y}, torch::kLong);
  batch.centerness = torch::rand({b, s, 1, x, y});
  batch.offset = torch::randn({b, s, 2, x, y}).masked_fill(torch::rand({b, s, 1, x, y}) < 0.5, kIgnoreValue);
  batch.flow = torch::randn({b, s, 2, x, y}).masked_fill(torch::rand({b, s, 1, x, y}) < 0.5, kIgnoreValue);
  batch.hdmap = torch::randint(0, 2, {b, 2, x, y}).to(torch::kFloat);
  const LossTerms t = ComputeLossTerms(out, batch, LossOptions());
  const double gamma = 0.95;
  EXPECT_TRUE(torch::allclose(
      t.segmentation, TopKSegmentationLoss(out.heads.segmentation, batch.segmentation, {1.0, 2.0}, 0.25, gamma)));
  EXPECT_TRUE(torch::allclose(t.centerness, CentreLoss(torch::sigmoid(out.heads.centerness), batch.centerness, gamma)));
  EXPECT_TRUE(torch::allclose(t.offset, MaskedL1Loss(out.heads.offset, batch.offset, gamma)));
  EXPECT_TRUE(torch::allclose(t.flow, MaskedL1Loss(out.heads.flow, batch.flow, gamma)));
  EXPECT_TRUE(torch::allclose(t.hdmap, HdMapLoss(out.hdmap_logits, batch.hdmap)));
  // And a discount of 0.95, not 1: the terms move when it changes.
  LossOptions undiscounted;
  undiscounted.set_future_discount(1.0);
  EXPECT_FALSE(torch::allclose(ComputeLossTerms(out, batch, undiscounted).segmentation, t.segmentation));
}

}  // namespace
}  // namespace tbp::train
