#include "core/distributed/sync_batch_norm.h"

#include <torch/torch.h>

#include <mutex>

namespace tbp::dist {
namespace {

std::mutex scope_mutex;
std::shared_ptr<Distributed> active_group;

// Every dimension but the channel axis 1.
std::vector<int64_t> ReduceDims(const torch::Tensor& x) {
  std::vector<int64_t> dims{0};
  for (int64_t d = 2; d < x.dim(); ++d) dims.push_back(d);
  return dims;
}

// [C] -> [1, C, 1, ...] broadcasting against x.
torch::Tensor PerChannel(const torch::Tensor& v, const torch::Tensor& x) {
  std::vector<int64_t> shape(x.dim(), 1);
  shape[1] = x.size(1);
  return v.view(shape);
}

class SyncBatchNormFunction : public torch::autograd::Function<SyncBatchNormFunction> {
 public:
  // Returns y; saves what backward needs. `group` travels as an address: the trainer's
  // scope outlives the step's backward.
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& x,
                               const torch::Tensor& weight, const torch::Tensor& bias, torch::Tensor running_mean,
                               torch::Tensor running_var, double average_factor, double eps, Distributed* group) {
    const int64_t channels = x.size(1);
    const std::vector<int64_t> dims = ReduceDims(x);
    const torch::Tensor xd = x.to(torch::kDouble);
    // On x's device, as the collective needs: the rank's GPU (NCCL) or the host (Gloo).
    torch::Tensor stats = torch::cat(
        {xd.sum(dims), (xd * xd).sum(dims), torch::full({1}, static_cast<double>(x.numel() / channels), xd.options())});
    ThrowIfError(group->AllReduceSum(stats, "batch-norm statistics all-reduce"));
    const double count = stats[2 * channels].item<double>();
    TORCH_CHECK(count > 1, "synchronised batch norm: ", count, " value per channel over all ranks; need more than 1");
    const torch::Tensor mean = stats.slice(0, 0, channels) / count;
    const torch::Tensor var = (stats.slice(0, channels, 2 * channels) / count - mean * mean).clamp_min(0);
    const torch::Tensor invstd = (var + eps).rsqrt();
    if (running_mean.defined()) {
      torch::NoGradGuard no_grad;
      running_mean.mul_(1 - average_factor).add_(mean.to(running_mean.dtype()), average_factor);
      running_var.mul_(1 - average_factor).add_((var * (count / (count - 1))).to(running_var.dtype()), average_factor);
    }
    const torch::Tensor mean_f = mean.to(x.dtype()), invstd_f = invstd.to(x.dtype());
    torch::Tensor y = (x - PerChannel(mean_f, x)) * PerChannel(invstd_f, x);
    if (weight.defined()) y = y * PerChannel(weight, x) + PerChannel(bias, x);
    ctx->save_for_backward({x, weight, mean_f, invstd_f});
    ctx->saved_data["count"] = count;
    ctx->saved_data["group"] = reinterpret_cast<int64_t>(group);
    return y;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor &x = saved[0], &weight = saved[1], &mean = saved[2], &invstd = saved[3];
    const double count = ctx->saved_data["count"].toDouble();
    auto* group = reinterpret_cast<Distributed*>(ctx->saved_data["group"].toInt());
    const torch::Tensor dy = grad_outputs[0];
    const int64_t channels = x.size(1);
    const std::vector<int64_t> dims = ReduceDims(x);
    const torch::Tensor xmu = x - PerChannel(mean, x);
    const torch::Tensor local = torch::cat({dy.sum(dims), (dy * xmu).sum(dims)}).to(torch::kDouble);
    torch::Tensor global = local.clone();
    ThrowIfError(group->AllReduceSum(global, "batch-norm gradient all-reduce"));
    const torch::Tensor sum_dy = global.slice(0, 0, channels).to(x.dtype()) / count;
    const torch::Tensor sum_dy_xmu = global.slice(0, channels, 2 * channels).to(x.dtype()) / count;
    const torch::Tensor scale = weight.defined() ? invstd * weight : invstd;
    const torch::Tensor dx =
        PerChannel(scale, x) * (dy - PerChannel(sum_dy, x) - xmu * PerChannel(invstd * invstd * sum_dy_xmu, x));
    torch::Tensor grad_weight, grad_bias;
    if (weight.defined()) {
      grad_weight = (local.slice(0, channels, 2 * channels).to(x.dtype()) * invstd);
      grad_bias = local.slice(0, 0, channels).to(x.dtype());
    }
    return {dx,
            grad_weight,
            grad_bias,
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor(),
            torch::Tensor()};
  }
};

}  // namespace

BatchNormSyncScope::BatchNormSyncScope(std::shared_ptr<Distributed> group) {
  std::lock_guard<std::mutex> lock(scope_mutex);
  previous_ = std::move(active_group);
  active_group = std::move(group);
}

BatchNormSyncScope::~BatchNormSyncScope() {
  std::lock_guard<std::mutex> lock(scope_mutex);
  active_group = std::move(previous_);
}

std::shared_ptr<Distributed> BatchNormSyncGroup() {
  std::lock_guard<std::mutex> lock(scope_mutex);
  return active_group;
}

torch::Tensor SyncBatchNormTrain(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                 torch::Tensor running_mean, torch::Tensor running_var, double average_factor,
                                 double eps, Distributed& group) {
  TORCH_CHECK(x.dim() >= 2, "synchronised batch norm: input must be [N, C, ...], got ", x.sizes());
  return SyncBatchNormFunction::apply(x.contiguous(), weight, bias, running_mean, running_var, average_factor, eps,
                                      &group);
}

SyncableBatchNormImpl::SyncableBatchNormImpl(int64_t input_dims, const torch::nn::BatchNormOptions& options)
    : options(options), input_dims_(input_dims) {
  reset();
}

void SyncableBatchNormImpl::reset() {
  if (options.affine()) {
    weight = register_parameter("weight", torch::empty({options.num_features()}));
    bias = register_parameter("bias", torch::empty({options.num_features()}));
  } else {
    weight = register_parameter("weight", torch::Tensor(), /*requires_grad=*/false);
    bias = register_parameter("bias", torch::Tensor(), /*requires_grad=*/false);
  }
  if (options.track_running_stats()) {
    running_mean = register_buffer("running_mean", torch::zeros({options.num_features()}));
    running_var = register_buffer("running_var", torch::ones({options.num_features()}));
    num_batches_tracked = register_buffer("num_batches_tracked", torch::tensor(0, torch::kLong));
  }
  reset_parameters();
}

void SyncableBatchNormImpl::reset_parameters() {
  torch::NoGradGuard no_grad;
  if (options.track_running_stats()) {
    running_mean.zero_();
    running_var.fill_(1);
    num_batches_tracked.zero_();
  }
  if (options.affine()) {
    weight.fill_(1);
    bias.zero_();
  }
}

torch::Tensor SyncableBatchNormImpl::forward(const torch::Tensor& input) {
  TORCH_CHECK(input.dim() == input_dims_, "batch norm: expected ", input_dims_, "D input, got ", input.dim(), "D ",
              input.sizes());
  // The running-average factor, as the stock module computes it: momentum, or 1 / batches
  // seen for a cumulative average.
  double factor = options.momentum().value_or(0.0);
  if (is_training() && options.track_running_stats()) {
    num_batches_tracked += 1;
    if (!options.momentum()) factor = 1.0 / num_batches_tracked.item<double>();
  }
  const std::shared_ptr<Distributed> group = BatchNormSyncGroup();
  if (is_training() && group && group->distributed()) {
    return SyncBatchNormTrain(input, weight, bias, running_mean, running_var, factor, options.eps(), *group);
  }
  // The stock module's check: batch statistics of one value per channel are meaningless.
  TORCH_CHECK(!is_training() || input.numel() / input.size(1) > 1,
              "Expected more than 1 value per channel when training, got input size ", input.sizes());
  return torch::batch_norm(input, weight, bias, running_mean, running_var,
                           is_training() || !options.track_running_stats(), factor, options.eps(),
                           /*cudnn_enabled=*/false);
}

void SyncableBatchNormImpl::pretty_print(std::ostream& stream) const {
  stream << "tbp::dist::SyncableBatchNorm" << input_dims_ - 2 << "d(" << options.num_features()
         << ", eps=" << options.eps() << ", momentum=" << options.momentum().value_or(-1)
         << ", affine=" << options.affine() << ", track_running_stats=" << options.track_running_stats() << ")";
}

}  // namespace tbp::dist
