#include "model/batched_node.h"

#include <ATen/ATen.h>

namespace tbp::model {

// Out of line so that the type has one home: the trainer's dynamic_cast finds nodes of any
// library or plugin.
BatchedNode::~BatchedNode() = default;

at::Tensor MergeLeading(const at::Tensor& t, int sample_rank) {
  TORCH_CHECK(t.dim() >= sample_rank, "MergeLeading: a tensor of per-sample rank ", sample_rank, " has shape ",
              t.sizes());
  // One leading axis already: the tensor itself, strides and all (a reshape would restride a
  // size-1 batch axis, and kernels such as oneDNN's convolutions pick their algorithm, and so
  // their rounding, by strides).
  if (t.dim() == sample_rank + 1) return t;
  std::vector<int64_t> shape = {-1};
  for (int64_t d = t.dim() - sample_rank; d < t.dim(); ++d) shape.push_back(t.size(d));
  return t.reshape(shape);
}

at::Tensor SplitLeading(const at::Tensor& t, const at::Tensor& like, int like_rank) {
  TORCH_CHECK(like.dim() >= like_rank && t.dim() >= 1, "SplitLeading: ", t.sizes(), " after ", like.sizes(),
              " of per-sample rank ", like_rank);
  std::vector<int64_t> shape(like.sizes().begin(), like.sizes().end() - like_rank);
  for (int64_t d = 1; d < t.dim(); ++d) shape.push_back(t.size(d));
  if (t.sizes().equals(shape)) return t;  // as MergeLeading: keep the strides
  return t.reshape(shape);
}

}  // namespace tbp::model
