// The training losses of FIERY's protocol (docs/evaluation.md) plus the HD-map term, as
// plain LibTorch functions over batched tensors. Frame t = 0 is the present; every term
// weights frame t by discount^t.
//
//   Segmentation  w[y] * CE per pixel, x discount^t, then per (sample, frame) the top
//                 k = int(top_k_ratio * X * Y) pixel losses, mean over all kept values.
//   Centre        squared error summed over the channel, x discount^t, mean over pixels.
//   Offset, flow  L1 summed over the 2 channels, x discount^t, mean over the pixels whose
//                 target channel 0 is not 255 in the whole batch; 0 when no pixel is valid.
//                 Across ranks the batch is the global one (ValidPixelNormaliser).
//   HD map        binary cross-entropy with logits, mean over pixels and classes.
//   Weighting     L = e^-s_seg L_seg + s_seg/2 + sum over r in {ctr, off, flow} of
//                 (e^-s_r L_r + s_r) / 2, the s learned and starting at 0; then
//                 + hdmap_weight * L_map. Without uncertainty: the plain sum.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <vector>

namespace tbp::train {

inline constexpr float kIgnoreValue = 255.0f;

// logits [B, S, C, X, Y], target integer [B, S, X, Y] with values in [0, C).
torch::Tensor TopKSegmentationLoss(const torch::Tensor& logits, const torch::Tensor& target,
                                   const std::vector<double>& class_weights, double top_k_ratio, double discount);
// pred, target [B, S, K, X, Y].
torch::Tensor CentreLoss(const torch::Tensor& pred, const torch::Tensor& target, double discount);
// The divisor of a masked L1 term from this process's valid-pixel count. Empty: the count
// itself. Data-parallel training passes the global count divided by the number of ranks, so
// that averaging the ranks' gradients normalises the global batch as one.
using ValidPixelNormaliser = std::function<double(int64_t local_count)>;
torch::Tensor MaskedL1Loss(const torch::Tensor& pred, const torch::Tensor& target, double discount,
                           const ValidPixelNormaliser& normaliser = {});
// logits, target [B, M, X, Y] (target 0/1, any dtype).
torch::Tensor HdMapLoss(const torch::Tensor& logits, const torch::Tensor& target);

// The four protocol terms, each a scalar.
struct LossTerms {
  torch::Tensor segmentation, centerness, offset, flow, hdmap;
};

class LossWeightingImpl : public torch::nn::Module {
 public:
  LossWeightingImpl(bool uncertainty, double hdmap_weight);
  // The total loss; the terms are unchanged.
  torch::Tensor forward(const LossTerms& terms);

  torch::Tensor s_segmentation, s_centerness, s_offset, s_flow;  // registered only with uncertainty

 private:
  bool uncertainty_;
  double hdmap_weight_;
};
TORCH_MODULE(LossWeighting);

}  // namespace tbp::train
