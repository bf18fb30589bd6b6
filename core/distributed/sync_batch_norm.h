// Batch norm whose training statistics span every rank's batch (PyTorch's SyncBatchNorm):
// with per-rank statistics, 2 ranks x batch 1 would normalise each sample by itself, which
// is not batch 2.
//
//   SyncableBatchNorm2d/3d   drop-in torch::nn::BatchNorm2d/3d (same options, parameter and
//                            buffer names and initial values, so checkpoints and torchvision
//                            weights load as before; find them with
//                            `as<SyncableBatchNormImpl>()`).
//                            In training mode inside a BatchNormSyncScope of a distributed
//                            handle they synchronise; otherwise they are the stock module.
//   Forward                  per channel, the sum and sum of squares over N, H, W (, T) are
//                            all-reduced with the element count, in double; mean and biased
//                            variance normalise, the unbiased variance updates running_var.
//   Backward                 sum(dy) and sum(dy * (x - mean)) are all-reduced, so dx is the
//                            gradient of the sum of every rank's loss; weight and bias get
//                            this rank's share, which the trainer's gradient average turns
//                            into the global batch's gradient (as DDP does).
// Every rank must run the same batch-norm layers in the same order (one collective each way).
#pragma once

#include <torch/nn/cloneable.h>
#include <torch/nn/options/batchnorm.h>

#include <memory>

#include "core/distributed/distributed.h"

namespace tbp::dist {

// While alive, training-mode SyncableBatchNorm layers synchronise over `group` (a
// single-process handle changes nothing). Process-wide: the trainer holds one for a run.
class BatchNormSyncScope {
 public:
  explicit BatchNormSyncScope(std::shared_ptr<Distributed> group);
  ~BatchNormSyncScope();
  BatchNormSyncScope(const BatchNormSyncScope&) = delete;
  BatchNormSyncScope& operator=(const BatchNormSyncScope&) = delete;

 private:
  std::shared_ptr<Distributed> previous_;
};

// The group of the innermost live scope, or null.
std::shared_ptr<Distributed> BatchNormSyncGroup();

// Training-mode batch norm of x [N, C, ...] over every rank of `group`; updates the running
// statistics (when defined) with `average_factor` as the stock module does.
torch::Tensor SyncBatchNormTrain(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                 torch::Tensor running_mean, torch::Tensor running_var, double average_factor,
                                 double eps, Distributed& group);

// Batch norm over x [N, C, ...] of `input_dims` dims (4: 2d, 5: 3d) with the stock module's
// options, parameters (weight, bias) and buffers (running_mean, running_var,
// num_batches_tracked), initialised as it does. A module of its own rather than a subclass of
// torch::nn::BatchNorm2dImpl: LibTorch does not export that class's base, so it cannot be
// derived from outside the library.
class SyncableBatchNormImpl : public torch::nn::Cloneable<SyncableBatchNormImpl> {
 public:
  SyncableBatchNormImpl(int64_t input_dims, const torch::nn::BatchNormOptions& options);
  void reset() override;
  void reset_parameters();
  torch::Tensor forward(const torch::Tensor& input);
  void pretty_print(std::ostream& stream) const override;

  torch::nn::BatchNormOptions options;
  torch::Tensor weight, bias, running_mean, running_var, num_batches_tracked;

 private:
  int64_t input_dims_;
};

class SyncableBatchNorm2dImpl : public SyncableBatchNormImpl {
 public:
  explicit SyncableBatchNorm2dImpl(const torch::nn::BatchNormOptions& options) : SyncableBatchNormImpl(4, options) {}
  explicit SyncableBatchNorm2dImpl(int64_t features) : SyncableBatchNorm2dImpl(torch::nn::BatchNormOptions(features)) {}
};
TORCH_MODULE(SyncableBatchNorm2d);

class SyncableBatchNorm3dImpl : public SyncableBatchNormImpl {
 public:
  explicit SyncableBatchNorm3dImpl(const torch::nn::BatchNormOptions& options) : SyncableBatchNormImpl(5, options) {}
  explicit SyncableBatchNorm3dImpl(int64_t features) : SyncableBatchNorm3dImpl(torch::nn::BatchNormOptions(features)) {}
};
TORCH_MODULE(SyncableBatchNorm3d);

}  // namespace tbp::dist
