// The trainer's visit order and its TBB loading pipeline (train/batch_loader.h).
#include "train/batch_loader.h"

#include <oneapi/tbb/parallel_pipeline.h>

#include <algorithm>
#include <atomic>
#include <random>
#include <utility>

#include "train/seed_streams.h"

namespace tbp::train {
namespace {

std::vector<nuscenes::Row> EpochOrder(const std::vector<nuscenes::Row>& samples, int64_t seed, int epoch) {
  std::vector<nuscenes::Row> order = samples;
  std::mt19937_64 rng(EpochOrderSeed(seed, epoch));
  // Fisher-Yates by hand: std::shuffle's draws are not specified by the standard.
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

void LoadVisit(const ExampleSource& source, bool augment, SampleVisit* visit) {
  try {
    StatusOr<TrainingExample> ex = source.Load(visit->row, augment, visit->augment_seed);
    if (ex.ok()) {
      visit->example = std::move(*ex);
    } else {
      visit->status = ex.status();
    }
  } catch (const std::exception& e) {
    visit->status = InternalError(e.what());
  }
}

// Loads `visits` with up to `prefetch` in flight and hands them to `consume` in order, on one
// thread at a time. `consume` returns false to stop early. Load errors are handed over too.
void LoadInOrder(const ExampleSource& source, std::vector<SampleVisit> visits, bool augment, int prefetch,
                 const std::function<bool(SampleVisit&)>& consume) {
  size_t next = 0;
  std::atomic<bool> stop{false};
  auto hand_out = [&](tbb::flow_control& fc) -> SampleVisit* {
    if (stop.load() || next >= visits.size()) {
      fc.stop();
      return nullptr;
    }
    return &visits[next++];
  };
  auto load = [&](SampleVisit* visit) -> SampleVisit* {
    if (!stop.load()) LoadVisit(source, augment, visit);
    return visit;
  };
  auto hand_over = [&](SampleVisit* visit) {
    if (stop.load()) return;
    if (!consume(*visit)) stop.store(true);
    visit->example = TrainingExample();  // release the tensors as soon as they are used
  };
  tbb::parallel_pipeline(static_cast<size_t>(std::max(1, prefetch)),
                         tbb::make_filter<void, SampleVisit*>(tbb::filter_mode::serial_in_order, hand_out) &
                             tbb::make_filter<SampleVisit*, SampleVisit*>(tbb::filter_mode::parallel, load) &
                             tbb::make_filter<SampleVisit*, void>(tbb::filter_mode::serial_in_order, hand_over));
}

Status SampleError(const ExampleSource& source, const SampleVisit& visit) {
  return Status(visit.status.code(), StrCat() << "sample '" << source.db().Str(source.db().sample(visit.row).token)
                                              << "': " << visit.status.message());
}

}  // namespace

std::vector<SampleVisit> TrainingVisits(const std::vector<nuscenes::Row>& samples, const VisitLayout& layout,
                                        int64_t first_step, int64_t end_step) {
  // Global visit k belongs to rank (k mod global batch) / batch_size.
  std::vector<SampleVisit> visits;
  const int64_t per_epoch = layout.steps_per_epoch * layout.global_batch;
  std::pair<int, std::vector<nuscenes::Row>> order{-1, {}};
  for (int64_t k = first_step * layout.global_batch; k < end_step * layout.global_batch; ++k) {
    if ((k % layout.global_batch) / layout.batch_size != layout.rank) continue;
    const int epoch = static_cast<int>(k / per_epoch);
    const int64_t position = k % per_epoch;
    if (order.first != epoch) order = {epoch, EpochOrder(samples, layout.seed, epoch)};
    SampleVisit visit;
    visit.epoch = epoch;
    visit.position = position;
    visit.row = order.second[position];
    visit.augment_seed = AugmentationSeed(layout.seed, epoch, position);
    visits.push_back(std::move(visit));
  }
  return visits;
}

std::vector<SampleVisit> ShardVisits(const std::vector<nuscenes::Row>& samples, int rank, int ranks) {
  std::vector<SampleVisit> visits;
  for (size_t i = rank; i < samples.size(); i += ranks) {
    SampleVisit visit;
    visit.row = samples[i];
    visits.push_back(std::move(visit));
  }
  return visits;
}

Status LoadBatches(const ExampleSource& source, std::vector<SampleVisit> visits, const BatchLoading& loading,
                   const BatchConsumer& consume) {
  Status failure;
  std::vector<TrainingExample> pending;
  LoadInOrder(source, std::move(visits), loading.augment, loading.prefetch, [&](SampleVisit& visit) {
    if (!visit.status.ok()) {
      failure = SampleError(source, visit);
      return false;
    }
    pending.push_back(std::move(visit.example));
    if (static_cast<int>(pending.size()) < loading.batch_size) return true;
    const bool go_on = consume(pending, visit.epoch);
    pending.clear();
    return go_on;
  });
  return failure;
}

}  // namespace tbp::train
