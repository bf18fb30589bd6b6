// What the trainer's ranks agree on and exchange (trainer.h "Ranks"): the check that every
// rank runs the same job, rank 0's weights and buffers, the bucketed gradient average, the
// global loss sums and valid-pixel count, and the joint decision to stop. Its own unit so that
// every collective of a run, whose order all ranks must keep alike, is in one place. On one
// process each is a no-op or a local computation, except where a comment says otherwise.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "core/distributed/distributed.h"
#include "core/status.h"
#include "data/nuscenes/database.h"
#include "proto/graph.pb.h"
#include "train/batch_losses.h"
#include "train/losses.h"
#include "train/train_options.pb.h"
#include "train/trainable_model.h"
#include "train/training_example.h"

namespace tbp::train {

// What must be the same on every rank before the first step.
struct RunIdentity {
  const GraphConfig& graph;
  const TrainOptions& options;
  const ExampleSource& source;  // names the split's samples
  const std::vector<nuscenes::Row>& train_samples;
  const std::vector<nuscenes::Row>& val_samples;
};

// Compares hashes of the graph, the options and the split across ranks; InvalidArgument naming
// the first rank and part that differ from rank 0's.
Status AgreeAcrossRanks(dist::Distributed& ranks, const RunIdentity& identity);

// Gives every rank rank 0's buffers and parameters, then the loss weighting's parameters.
Status BroadcastModelFromRankZero(dist::Distributed& ranks, const TrainableModel& model, LossWeighting& weighting);

// Without synchronised batch norm, gives every rank rank 0's buffers (a no-op with it).
Status BroadcastBuffersFromRankZero(dist::Distributed& ranks, const TrainableModel& model, bool sync_batch_norm);

// Sums every trainable parameter's gradient across ranks in buckets of `bucket_mb` MiB and
// divides by the world size.
Status AverageGradients(dist::Distributed& ranks, const std::vector<torch::Tensor>& params, int bucket_mb);

// Sums `sum`'s values over the ranks, in place (the all-reduce runs on one process too).
Status AllReduceLossSums(dist::Distributed& ranks, LossValues* sum, const std::string& what);

// MaskedL1Loss's divisor across ranks: the global count of valid pixels over the world size.
ValidPixelNormaliser GlobalValidPixelNormaliser(dist::Distributed& ranks);

// True when `here` or any other rank's request is true.
StatusOr<bool> AgreeToStop(dist::Distributed& ranks, bool here);

}  // namespace tbp::train
