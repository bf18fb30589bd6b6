// The validation pass of training (trainer.h): a model's mean losses over a split in eval
// mode, sharded across ranks. Its own unit because it is a whole pass of its own, which the
// trainer runs at each epoch's end and the tests call directly.
#pragma once

#include <vector>

#include "core/distributed/distributed.h"
#include "core/status.h"
#include "data/nuscenes/database.h"
#include "train/batch_losses.h"
#include "train/train_options.pb.h"
#include "train/trainable_model.h"
#include "train/training_example.h"

namespace tbp::train {

// Mean losses of `model` over `samples` in eval mode (no augmentation, no gradients). The
// total is the plain sum of the terms (hdmap weighted), not the learned weighting, so runs
// with different learned weights compare. With a distributed `group`, rank r scores samples
// r, r+W, ... and every rank returns the mean over all of them.
StatusOr<LossValues> ValidationLoss(TrainableModel& model, const ExampleSource& source,
                                    const std::vector<nuscenes::Row>& samples, const TrainOptions& options,
                                    dist::Distributed* group = nullptr);

}  // namespace tbp::train
