// The validation pass (train/validation_loss.h).
#include "train/validation_loss.h"

#include <c10/util/Exception.h>

#include <algorithm>

#include "core/distributed/rank_device.h"
#include "train/batch_device.h"
#include "train/batch_loader.h"
#include "train/rank_sync.h"

namespace tbp::train {

StatusOr<LossValues> ValidationLoss(TrainableModel& model, const ExampleSource& source,
                                    const std::vector<nuscenes::Row>& samples, const TrainOptions& options,
                                    dist::Distributed* group) {
  LossWeighting plain(false, options.loss().hdmap_weight());
  model.Train(false);
  LossValues sum;
  Status failure;
  const int rank = group ? group->rank() : 0, ranks = group ? group->world_size() : 1;
  BatchLoading loading;
  loading.prefetch = std::max(1, options.prefetch());
  auto score = [&](std::vector<TrainingExample>& one, int /*epoch*/) {
    dist::MakeDeviceCurrent(model.device());  // on the loader's thread (trainer.cc, TrainBatch)
    try {
      torch::NoGradGuard no_grad;
      Batch batch = Collate(one);
      MoveBatchToDevice(&batch, model.device());
      const LossTerms terms = ComputeLossTerms(model.Forward(batch.inputs), batch, options.loss());
      AccumulateLosses(&sum, terms, plain->forward(terms), 1);
    } catch (const c10::Error& e) {
      failure = InternalError(StrCat() << "validation on sample '" << one.front().token
                                       << "': " << e.what_without_backtrace());
    }
    return failure.ok();
  };
  const Status loaded = LoadBatches(source, ShardVisits(samples, rank, ranks), loading, score);
  model.Train(true);
  TBP_RETURN_IF_ERROR(loaded);
  TBP_RETURN_IF_ERROR(failure);
  if (group != nullptr && group->distributed()) {
    TBP_RETURN_IF_ERROR(AllReduceLossSums(*group, &sum, "validation-loss all-reduce"));
  }
  return MeanLosses(sum);
}

}  // namespace tbp::train
