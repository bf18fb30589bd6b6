// The training loop of `tbp train`: a graph's model (TrainableModel), the protocol's losses,
// AdamW with cosine decay, a TBB data pipeline, checkpoints that resume exactly.
//
//   Data       tbb::parallel_pipeline: a serial source of (epoch, position) tokens, a parallel
//              stage that decodes and labels the sample (ExampleSource::Load), and a serial
//              in-order sink that collates batches and runs the optimiser step. At most
//              `prefetch` samples are loaded ahead of the step, so the loader keeps the cores
//              busy while the model steps without holding the dataset in memory.
//   Order      epoch e visits the split in a permutation drawn from (seed, e); sample i of
//              epoch e is augmented with a seed drawn from (seed, e, i); LibTorch's generator is
//              reseeded from (seed, step) before each step. A run is therefore a function of the
//              options and the step count alone, which is what makes `resume` exact.
//   Files      under out/: checkpoint.pt (the model, loadable by tbp run / eval --checkpoint),
//              train_state.pt (model, optimiser, loss weights, step), train_log.jsonl (one
//              object per step), val_log.jsonl (one per epoch). Both .pt files are written to a
//              temporary name and renamed. Resuming truncates train_log.jsonl to the saved step.
//   Errors     a sample that fails to load stops training with the sample's token and the
//              reason (e.g. the unreadable image's path); nothing is skipped silently.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "proto/graph.pb.h"
#include "stages/train/losses.h"
#include "stages/train/train_options.pb.h"
#include "stages/train/trainable_model.h"
#include "stages/train/training_example.h"

namespace tbp::train {

// Loss values of one step or one validation pass (doubles, averaged over the batch).
struct LossValues {
  double total = 0, segmentation = 0, centerness = 0, offset = 0, flow = 0, hdmap = 0;
  int64_t samples = 0;
};

struct StepRecord {
  int64_t step = 0;  // 1-based: the number of optimiser steps taken
  int64_t total_steps = 0;
  int epoch = 0;     // 0-based epoch of the step
  LossValues loss;
  double learning_rate = 0, grad_norm = 0, step_seconds = 0, samples_per_second = 0, data_wait_seconds = 0;
};

struct EpochRecord {
  int epoch = 0;  // 0-based, the epoch just finished
  int64_t step = 0;
  std::string checkpoint;  // the model checkpoint written at its end
  bool has_validation = false;
  LossValues validation;
};

struct TrainSettings {
  GraphConfig graph;
  TrainOptions options;
  std::string dataroot, version = "v1.0-trainval", split;
  std::string out;
  bool resume = false;
  // Starting weights for a fresh run (a model checkpoint); empty = the graph's seeded weights.
  std::string init_checkpoint;
  // Stop once this many steps are done in total (0 = never), saving the state: the schedule
  // still spans the whole run, as when a run is interrupted.
  int64_t stop_after_steps = 0;
  // Called once before the first step: the step a run starts from and the run's last step.
  std::function<void(int64_t start_step, int64_t total_steps)> on_start;
  std::function<void(const StepRecord&)> on_step;
  // Runs after each epoch's checkpoint (the tool runs tbp eval there); an error stops training.
  std::function<Status(const EpochRecord&)> on_epoch_end;
};

struct TrainSummary {
  int64_t steps = 0;
  int64_t resumed_from = 0;
  int64_t train_samples = 0;
  std::string checkpoint;
  LossValues last_validation;
};

// The losses of a batch's outputs (no weighting).
LossTerms ComputeLossTerms(const ModelOutputs& outputs, const Batch& batch, const LossOptions& options);

// Class weights of the options, or FIERY's [1, 2].
std::vector<double> SegmentationClassWeights(const LossOptions& options);

StatusOr<TrainSummary> Train(const TrainSettings& settings);

// Mean losses of `model` over `samples` in eval mode (no augmentation, no gradients). The
// total is the plain sum of the terms (hdmap weighted), not the learned weighting, so runs
// with different learned weights compare.
StatusOr<LossValues> ValidationLoss(TrainableModel& model, const ExampleSource& source,
                                    const std::vector<nuscenes::Row>& samples, const TrainOptions& options);

}  // namespace tbp::train
