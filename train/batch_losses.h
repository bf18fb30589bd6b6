// A batch's losses as the trainer computes and reports them: the protocol's terms of a
// batch's outputs, and the LossValues of a step or a validation pass, summed per sample and
// averaged. Their own unit because the training step, validation and the ranks' all-reduce
// (train/rank_sync.h) all build them the same way.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

#include "train/losses.h"
#include "train/train_options.pb.h"
#include "train/trainable_model.h"
#include "train/training_example.h"

namespace tbp::train {

// Loss values of one step or one validation pass (doubles, averaged over the batch).
struct LossValues {
  double total = 0, segmentation = 0, centerness = 0, offset = 0, flow = 0, hdmap = 0;
  int64_t samples = 0;
};

// The losses of a batch's outputs (no weighting); `normaliser` as MaskedL1Loss's.
LossTerms ComputeLossTerms(const ModelOutputs& outputs, const Batch& batch, const LossOptions& options,
                           const ValidPixelNormaliser& normaliser = {});

// Class weights of the options, or FIERY's [1, 2].
std::vector<double> SegmentationClassWeights(const LossOptions& options);

// Adds a batch's mean losses to `sum` as sums over its `samples` samples (an undefined term
// adds 0), so that batches of different sizes and ranks add up exactly.
void AccumulateLosses(LossValues* sum, const LossTerms& terms, const torch::Tensor& total, int64_t samples);

// The sums divided by their sample count; unchanged when there are no samples.
LossValues MeanLosses(LossValues sum);

}  // namespace tbp::train
