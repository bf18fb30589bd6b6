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
//   Ranks      with a distributed handle of W ranks (torchrun), batch_size is per rank and
//              the global batch is W x batch_size: global step k takes positions
//              [k*W*B, (k+1)*W*B) of the epoch's order and rank r the r-th B of them, so the
//              samples, their augmentation seeds and the schedule are those of one process
//              with batch W*B. Parameters and buffers start as rank 0's; gradients are summed
//              in buckets and divided by W; the masked L1 terms divide by the global count of
//              valid pixels; batch norm syncs its statistics (TrainOptions.sync_batch_norm);
//              validation is sharded and its sums all-reduced. Rank 0 alone writes files and
//              logs; a resumed run reads rank 0's train_state.pt and sends it to every rank.
//              Before the first step the ranks compare hashes of the graph, the options and
//              the split, and refuse to start when one differs, naming the rank.
//   Device     the graph's executor.device; under torchrun "cuda" is each rank's own GPU,
//              cuda:LOCAL_RANK (core/distributed/rank_device.h), made current, and the ranks'
//              device collectives go through NCCL there (gradients, weights, batch-norm
//              statistics), the host values' through Gloo (loss sums, counts, the state file).
//              The model, the loss weighting and so the optimiser's state live on it; each
//              batch's images and targets are moved there (train/batch_device.h); the .pt files
//              hold host tensors whichever device wrote them, and load onto the model's device.
//   Units      trainer.cc runs these as named steps; the loader is train/batch_loader.h, the
//              seeds train/seed_streams.h, the collectives train/rank_sync.h, the .pt files
//              train/training_state_io.h, the logs train/training_log.h, the losses
//              train/batch_losses.h and validation train/validation_loss.h (both included here).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/distributed/distributed.h"
#include "core/status.h"
#include "proto/graph.pb.h"
#include "train/batch_losses.h"
#include "train/losses.h"
#include "train/train_options.pb.h"
#include "train/trainable_model.h"
#include "train/training_example.h"
#include "train/validation_loss.h"

namespace tbp::train {

struct StepRecord {
  int64_t step = 0;  // 1-based: the number of optimiser steps taken
  int64_t total_steps = 0;
  int epoch = 0;  // 0-based epoch of the step
  LossValues loss;
  double learning_rate = 0, grad_norm = 0, step_seconds = 0, samples_per_second = 0, data_wait_seconds = 0;
  double allreduce_seconds = 0;  // of step_seconds: the gradient all-reduce (0 on one process)
};

struct EpochRecord {
  int epoch = 0;  // 0-based, the epoch just finished
  int64_t step = 0;
  std::string checkpoint;  // the model checkpoint written at its end
  std::string device;      // where this rank trains ("cpu", "cuda:1"): where its eval runs too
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
  // The job's ranks (null = one process). Every rank calls Train with the same settings.
  std::shared_ptr<dist::Distributed> distributed;
  // Called once before the first step, on rank 0: the step a run starts from and its last step.
  std::function<void(int64_t start_step, int64_t total_steps)> on_start;
  std::function<void(const StepRecord&)> on_step;  // rank 0 only; the losses are global means
  // Asked after every step (on every rank; under ranks any rank's true stops all of them at
  // that step): true saves the state at the last completed step and ends training there,
  // as stop_after_steps does (TrainSummary::interrupted). The tool asks "did SIGINT/SIGTERM
  // arrive".
  std::function<bool()> stop_requested;
  // Runs on every rank after each epoch's checkpoint (the tool runs a sharded tbp eval
  // there); an error stops training.
  std::function<Status(const EpochRecord&)> on_epoch_end;
};

struct TrainSummary {
  int64_t steps = 0;
  int64_t resumed_from = 0;
  int64_t train_samples = 0;
  std::string checkpoint;
  LossValues last_validation;
  bool interrupted = false;  // stop_requested ended it; checkpoint holds `steps`
};

StatusOr<TrainSummary> Train(const TrainSettings& settings);

}  // namespace tbp::train
