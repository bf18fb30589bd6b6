// BatchedNode: a node whose per-sample work is also one batched, differentiable function of
// named tensors, so that `tbp train` trains the model the graph runs and not a copy of it.
//
//   Batches   A batched tensor is the tensor the node's port carries for one sample, with
//             leading axes in front: the batch B, then the window frame F (oldest first), then
//             the camera N, as many of them as the sample's fan-outs have not gathered yet.
//             Camera features are [B, F, N, C, h, w] before and after GatherNode; PoseSync's
//             bev is [B, F, C, X, Y] before and after the frames' GatherNode. So a gather is
//             the identity here, and a node handles "any leading axes" by flattening them.
//   Checks    Before ForwardBatch the trainer checks each input batch against the node's port
//             types (core/input_tensor.h, CheckBatchTensors: the port's dims are a tensor's last
//             dims), so a node reads its declared tensors without checking them again.
//   Context   What a per-sample node reads from the packet's message (the SampleRef) comes in
//             BatchContext: each window frame's flat BEV pose.
//   Outputs   The tensors the node's ports carry, except that an output the port carries after
//             an activation (sigmoid, softmax) comes raw, named "<name>_logits": losses take
//             logits. The node's Process calls the same forward on a batch of one and applies
//             the activation.
//   Modules   A node that owns a model part returns its module (the one its Open prepared:
//             seeded, or loaded from the run's checkpoint); the trainer optimises it in place.
// The trainer runs the nodes that own a part and every node on a stream from the image
// decoder to one of them, in the graph's topological order, through ForwardBatch
// (train/trainable_model.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <map>
#include <string>
#include <vector>

#include "core/input_tensor.h"
#include "core/status.h"
#include "model/model_part.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

using TensorBatch = std::map<std::string, at::Tensor>;  // by tensor name

struct BatchContext {
  at::Tensor frame_bev_to_global;  // double [B, F, 4, 4]: each frame's yaw-only LIDAR_TOP ego pose
  int64_t batch() const { return frame_bev_to_global.size(0); }
  int64_t frames() const { return frame_bev_to_global.size(1); }
};

class BatchedNode {
 public:
  virtual ~BatchedNode();
  // `inputs`: the tensors on each input port, in contract order; returns each output port's.
  virtual StatusOr<std::vector<TensorBatch>> ForwardBatch(const std::vector<TensorBatch>& inputs,
                                                          const BatchContext& context) = 0;
  // The module of the node's model part, or null for a node without weights.
  virtual ModulePtr PartModule() const { return nullptr; }
};

// `t` [lead..., s...] with its leading axes merged: [L, s...], s being the last `sample_rank`.
at::Tensor MergeLeading(const at::Tensor& t, int sample_rank);
// `t` [L, s...] back to [lead..., s...], the leading axes taken from `like` (per-sample rank
// `like_rank`).
at::Tensor SplitLeading(const at::Tensor& t, const at::Tensor& like, int like_rank);

}  // namespace tbp::model
