// A batch's loss terms and the sums and means of LossValues (train/batch_losses.h).
#include "train/batch_losses.h"

namespace tbp::train {

std::vector<double> SegmentationClassWeights(const LossOptions& options) {
  if (options.segmentation_class_weight_size() == 0) return {1.0, 2.0};
  return {options.segmentation_class_weight().begin(), options.segmentation_class_weight().end()};
}

LossTerms ComputeLossTerms(const ModelOutputs& out, const Batch& batch, const LossOptions& options,
                           const ValidPixelNormaliser& normaliser) {
  LossTerms t;
  const double gamma = options.future_discount();
  t.segmentation = TopKSegmentationLoss(out.heads.segmentation, batch.segmentation, SegmentationClassWeights(options),
                                        options.top_k_ratio(), gamma);
  // The head's centerness is a logit; the graph applies the sigmoid (HeadsNode).
  t.centerness = CentreLoss(torch::sigmoid(out.heads.centerness), batch.centerness, gamma);
  t.offset = MaskedL1Loss(out.heads.offset, batch.offset, gamma, normaliser);
  t.flow = MaskedL1Loss(out.heads.flow, batch.flow, gamma, normaliser);
  t.hdmap = HdMapLoss(out.hdmap_logits, batch.hdmap);
  return t;
}

void AccumulateLosses(LossValues* sum, const LossTerms& t, const torch::Tensor& total, int64_t samples) {
  auto v = [&](const torch::Tensor& x) { return x.defined() ? x.item<double>() * samples : 0.0; };
  sum->total += v(total);
  sum->segmentation += v(t.segmentation);
  sum->centerness += v(t.centerness);
  sum->offset += v(t.offset);
  sum->flow += v(t.flow);
  sum->hdmap += v(t.hdmap);
  sum->samples += samples;
}

LossValues MeanLosses(LossValues sum) {
  if (sum.samples == 0) return sum;
  const double n = static_cast<double>(sum.samples);
  for (double* x : {&sum.total, &sum.segmentation, &sum.centerness, &sum.offset, &sum.flow, &sum.hdmap}) *x /= n;
  return sum;
}

}  // namespace tbp::train
