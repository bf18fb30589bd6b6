#include "train/losses.h"

namespace tbp::train {
namespace {

// [1, S, 1, ...] of discount^t broadcasting against [B, S, ...] tensors of `dims` dims.
torch::Tensor DiscountWeights(int64_t frames, double discount, int64_t dims, const torch::TensorOptions& options) {
  torch::Tensor w = torch::pow(torch::full({frames}, discount, options.dtype(torch::kDouble)),
                               torch::arange(frames, options.dtype(torch::kDouble)))
                        .to(options.dtype());
  std::vector<int64_t> shape(dims, 1);
  shape[1] = frames;
  return w.view(shape);
}

void CheckSameShape(const torch::Tensor& pred, const torch::Tensor& target, const char* what) {
  TORCH_CHECK(pred.dim() == 5 && pred.sizes() == target.sizes(), what,
              ": pred and target must be the same [B, S, K, X, Y], got ", pred.sizes(), " and ", target.sizes());
}

}  // namespace

torch::Tensor TopKSegmentationLoss(const torch::Tensor& logits, const torch::Tensor& target,
                                   const std::vector<double>& class_weights, double top_k_ratio, double discount) {
  TORCH_CHECK(logits.dim() == 5, "segmentation loss: logits must be [B, S, C, X, Y], got ", logits.sizes());
  const int64_t b = logits.size(0), s = logits.size(1), c = logits.size(2), x = logits.size(3), y = logits.size(4);
  TORCH_CHECK(target.sizes() == torch::IntArrayRef({b, s, x, y}),
              "segmentation loss: target must be [B, S, X, Y] = ", torch::IntArrayRef({b, s, x, y}), ", got ",
              target.sizes());
  TORCH_CHECK(static_cast<int64_t>(class_weights.size()) == c, "segmentation loss: ", class_weights.size(),
              " class weights for ", c, " classes");
  const torch::Tensor weight = torch::tensor(class_weights, logits.options().dtype(torch::kDouble)).to(logits.dtype());
  // [B*S, C, X, Y] for cross_entropy's class axis 1.
  torch::Tensor per_pixel = torch::nn::functional::cross_entropy(
      logits.reshape({b * s, c, x, y}), target.reshape({b * s, x, y}).to(torch::kLong),
      torch::nn::functional::CrossEntropyFuncOptions().weight(weight).reduction(torch::kNone));
  per_pixel = per_pixel.view({b, s, x * y}) * DiscountWeights(s, discount, 3, logits.options());
  const int64_t k = std::max<int64_t>(1, static_cast<int64_t>(top_k_ratio * static_cast<double>(x * y)));
  return std::get<0>(per_pixel.topk(std::min(k, x * y), /*dim=*/2)).mean();
}

torch::Tensor CentreLoss(const torch::Tensor& pred, const torch::Tensor& target, double discount) {
  CheckSameShape(pred, target, "centre loss");
  const torch::Tensor per_pixel = (pred - target).pow(2).sum(2);  // [B, S, X, Y]
  return (per_pixel * DiscountWeights(pred.size(1), discount, 4, pred.options())).mean();
}

torch::Tensor MaskedL1Loss(const torch::Tensor& pred, const torch::Tensor& target, double discount,
                           const ValidPixelNormaliser& normaliser) {
  CheckSameShape(pred, target, "L1 loss");
  const torch::Tensor valid = target.select(2, 0).ne(kIgnoreValue);  // [B, S, X, Y]
  const torch::Tensor per_pixel =
      (pred - target).abs().sum(2) * DiscountWeights(pred.size(1), discount, 4, pred.options());
  const int64_t count = valid.sum().item<int64_t>();
  const double divisor = normaliser ? normaliser(count) : static_cast<double>(count);
  // where() keeps the ignored pixels' 255s out of the sum and out of the gradient.
  const torch::Tensor total = torch::where(valid, per_pixel, torch::zeros_like(per_pixel)).sum();
  return divisor <= 0 ? total * 0 : total / divisor;
}

torch::Tensor HdMapLoss(const torch::Tensor& logits, const torch::Tensor& target) {
  TORCH_CHECK(logits.dim() == 4 && logits.sizes() == target.sizes(),
              "HD-map loss: logits and target must be the same [B, M, X, Y], got ", logits.sizes(), " and ",
              target.sizes());
  return torch::nn::functional::binary_cross_entropy_with_logits(logits, target.to(logits.dtype()));
}

LossWeightingImpl::LossWeightingImpl(bool uncertainty, double hdmap_weight)
    : uncertainty_(uncertainty), hdmap_weight_(hdmap_weight) {
  if (uncertainty_) {
    s_segmentation = register_parameter("segmentation", torch::zeros({}));
    s_centerness = register_parameter("centerness", torch::zeros({}));
    s_offset = register_parameter("offset", torch::zeros({}));
    s_flow = register_parameter("flow", torch::zeros({}));
  }
}

torch::Tensor LossWeightingImpl::forward(const LossTerms& t) {
  torch::Tensor total;
  if (uncertainty_) {
    // Segmentation is a classification term (factor e^-s); the regressions take half of it.
    total = torch::exp(-s_segmentation) * t.segmentation + 0.5 * s_segmentation;
    for (auto [s, term] :
         {std::pair{s_centerness, t.centerness}, std::pair{s_offset, t.offset}, std::pair{s_flow, t.flow}}) {
      total = total + 0.5 * torch::exp(-s) * term + 0.5 * s;
    }
  } else {
    total = t.segmentation + t.centerness + t.offset + t.flow;
  }
  if (t.hdmap.defined() && hdmap_weight_ != 0.0) total = total + hdmap_weight_ * t.hdmap;
  return total;
}

}  // namespace tbp::train
