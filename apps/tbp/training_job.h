// One training job as `tbp train` and `tbp ablate` run it: train a resolved graph with the
// trainer (train/trainer.h), show progress, and at each epoch end evaluate the
// checkpoint on the validation split with `tbp eval`'s graph (out/val/epoch_<e>/), copying
// the latest metrics.json and metrics.md to out/.
#pragma once

#include <string>
#include <vector>

#include "apps/tbp/ranks.h"
#include "core/status.h"
#include "proto/graph.pb.h"
#include "train/train_options.pb.h"

namespace tbp::app {

// A TrainOptions text file (empty path = defaults), then `field.sub=value` overrides.
StatusOr<TrainOptions> LoadTrainOptions(const std::string& path, const std::vector<std::string>& sets);

struct TrainingJob {
  GraphConfig graph;
  std::string graph_path;  // for messages
  TrainOptions options;
  std::string dataroot, version = "v1.0-trainval", split;
  std::string out;
  std::string init_checkpoint;
  bool resume = false;
  bool evaluate = true;  // run tbp eval on options.val_split at each epoch end
};

// Returns an exit code: 0 done, 1 training failed, 2 bad options. With launched `ranks`
// every rank calls it: rank 0 writes the folder and prints, the epoch-end eval is sharded.
int RunTrainingJob(const std::string& who, const TrainingJob& job, const Ranks* ranks = nullptr);

}  // namespace tbp::app
