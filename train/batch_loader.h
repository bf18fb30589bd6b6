// The trainer's data (trainer.h "Data", "Order" and "Ranks"): which samples a rank visits, in
// which order and with which augmentation seeds, and the TBB pipeline that loads them ahead of
// the step and hands them over in order, batch by batch. Its own unit because it decides what
// every step sees, apart from what the step does with it.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "core/status.h"
#include "data/nuscenes/database.h"
#include "train/training_example.h"

namespace tbp::train {

// One sample visit on its way through the pipeline.
struct SampleVisit {
  int epoch = 0;
  int64_t position = 0;  // in the epoch's order
  nuscenes::Row row = nuscenes::kNoRow;
  uint64_t augment_seed = 0;
  TrainingExample example;
  Status status;
};

// How the training visits are laid out: global step k takes positions [k*G, (k+1)*G) of its
// epoch's order (G = global_batch), and rank r the r-th batch_size of them.
struct VisitLayout {
  int64_t seed = 0;
  int batch_size = 1;  // per rank
  int64_t global_batch = 1;
  int64_t steps_per_epoch = 1;
  int rank = 0;
};

// Every visit of `layout.rank` from global step `first_step` up to `end_step`, in order: the
// run is a function of the step count.
std::vector<SampleVisit> TrainingVisits(const std::vector<nuscenes::Row>& samples, const VisitLayout& layout,
                                        int64_t first_step, int64_t end_step);

// Samples rank, rank + ranks, ... of `samples`, unaugmented (validation's shard).
std::vector<SampleVisit> ShardVisits(const std::vector<nuscenes::Row>& samples, int rank, int ranks);

struct BatchLoading {
  bool augment = false;
  int prefetch = 1;  // samples in flight (at least 1)
  int batch_size = 1;
};

// Receives each batch and the epoch of its last sample; false stops loading. The loader empties
// the batch after it returns; it may empty it sooner to release the tensors.
using BatchConsumer = std::function<bool(std::vector<TrainingExample>& batch, int epoch)>;

// Loads `visits` with up to `loading.prefetch` in flight and hands every batch_size consecutive
// examples to `consume` in order, on one thread at a time. A sample that fails to load stops
// loading: its error, naming the sample's token, is returned and nothing after it is consumed.
Status LoadBatches(const ExampleSource& source, std::vector<SampleVisit> visits, const BatchLoading& loading,
                   const BatchConsumer& consume);

}  // namespace tbp::train
