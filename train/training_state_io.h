// The files that make a training run resumable (trainer.h "Files"): out/checkpoint.pt (the
// model) and out/train_state.pt (model, loss weighting, optimiser, step and the run's shape),
// each written to a temporary name and renamed, and train_state.pt read back on --resume by
// rank 0 for every rank. Its own unit because the archive's keys and their order are the file
// format: writing and reading sit side by side. Both files hold host tensors whichever device
// trained, and the state loads onto the model's device (trainer.h "Device").
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <filesystem>

#include "core/distributed/distributed.h"
#include "core/status.h"
#include "train/losses.h"
#include "train/trainable_model.h"

namespace tbp::train {

// What train_state.pt holds besides the step (not owned).
struct TrainingState {
  TrainableModel* model = nullptr;
  LossWeighting* weighting = nullptr;
  torch::optim::AdamW* optimizer = nullptr;
};

// What a resumed run must share with the run that saved the state; train_state.pt records it.
struct RunShape {
  int64_t global_batch = 0;  // batch_size x ranks
  int64_t seed = 0;
  int64_t samples = 0;  // of the train split
};

// Writes out/checkpoint.pt, then out/train_state.pt with `step` completed steps.
Status SaveTrainingState(const std::filesystem::path& out, const TrainingState& state, const RunShape& shape,
                         int64_t step);

// Rank 0 reads out/train_state.pt and sends it to every rank ('+' then the bytes, or '-' then
// why not), so the other machines need no copy of the run folder; each rank checks it against
// `shape`, loads it into `state` and returns its step.
StatusOr<int64_t> ResumeTrainingState(dist::Distributed& ranks, const std::filesystem::path& out,
                                      const TrainingState& state, const RunShape& shape);

}  // namespace tbp::train
