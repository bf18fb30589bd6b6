// The model of a graph as one differentiable function, for training: the graph's own nodes.
//
// The graph runs the model one sample, one camera or frame per task; training needs the same
// computation over a batch with gradients. TrainableModel opens the graph's nodes that own a
// model part and every node on a stream from the image decoder to one of them (the "model
// path"; a side branch that feeds no part, such as a sink, is not on it), as
// `tbp run` opens them (same options, same seeds, so a seeded TrainableModel and a seeded
// `tbp run` hold identical weights), and runs each through its batched forward
// (model/batched_node.h) in the graph's topological order, stream by stream as the graph
// wires them. The trainer optimises the modules those nodes hold. So a graph a user changes,
// a node with weights added by an overlay, trains as it runs; a node on the path without a
// batched forward is an error naming it.
//
//   In    the decoder's output stream: image, intrinsics, sensor_to_ego, ego_to_global
//         [B, F, N, ...] (F = T + 1 frames oldest first, N cameras); BatchContext: each
//         frame's BEV frame (ModelInputs::bev_to_global).
//   Out   segmentation_logits, centerness_logits, offset, flow [B, T'+1, k, X, Y] and
//         hdmap_logits [B, M, X, Y], wherever on the path they are produced.
// What the data side must produce is read from the nodes' options by their type: the
// decoder's image size (tbp.ImageDecodeOptions), the buffer's frames
// (tbp.TemporalBufferOptions), the temporal model's future frames and grid.
//
// Device   the nodes open with the model's device in their RunParams (kRunDeviceParam), so
//          every part's module is there after Open (model/model_part.h). Forward takes a
//          batch wherever it lives: each node moves what it computes with to its module
//          (the backbone uploads the images, the graph's nodes read poses on the host), and
//          the model tensors between the nodes stay on the device, as the batch checks require.
// Precision executor.precision BF16 (a CUDA device only): each node's forward under CUDA
//          autocast in bfloat16, its outputs back in float32 (docs/gpu.md), so the losses and
//          the master weights stay float32.
#pragma once

#include <c10/core/Device.h>
#include <torch/torch.h>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/node.h"
#include "core/status.h"
#include "geometry/bev_grid.h"
#include "model/checkpoint.h"
#include "model/heads/bev_decoder.h"
#include "model/model_part.h"
#include "proto/graph.pb.h"

namespace tbp::train {

// What the data side must produce for a graph.
struct ModelSpec {
  int image_height = 0, image_width = 0;
  std::array<float, 3> mean{}, std{};
  int frames = 3;         // T + 1
  int future_frames = 4;  // T'
  geometry::BevGrid grid;
  bool warp = false;  // lift-splat + rigid BEV warp (the 'Warp' ablation) instead of PoseSync
};

// One batch of model inputs; F = T + 1 frames oldest first, N cameras.
struct ModelInputs {
  torch::Tensor images;         // float [B, F, N, 3, H, W], normalised
  torch::Tensor intrinsics;     // float [B, F, N, 3, 3] of the prepared image
  torch::Tensor sensor_to_ego;  // float [B, F, N, 4, 4]
  torch::Tensor ego_to_global;  // float [B, F, N, 4, 4]
  torch::Tensor bev_to_global;  // double [B, F, 4, 4]: each frame's BEV frame; the last is the present's
};

struct ModelOutputs {
  model::BevHeadOutputs heads;  // raw: segmentation logits, centerness logits, offset, flow [B, T'+1, k, X, Y]
  torch::Tensor hdmap_logits;   // [B, M, X, Y]
};

class TrainableModel {
 public:
  // Errors: the graph's own (BuildGraph), a node of the path that does not open or has no
  // batched forward, a part owned twice. With `checkpoint`, every part loads from it as the
  // nodes' Open loads a run's --checkpoint; else the weights are seeded. The model lives on
  // `device` (the trainer's choice for its rank), else on the graph's executor.device.
  static StatusOr<std::unique_ptr<TrainableModel>> Create(const GraphConfig& config, const std::string& checkpoint = "",
                                                          std::optional<c10::Device> device = std::nullopt);
  ~TrainableModel();

  ModelOutputs Forward(const ModelInputs& inputs);

  const ModelSpec& spec() const { return spec_; }
  c10::Device device() const { return device_; }
  void Train(bool on);
  // The backbone's parameters and all others (they get different learning rates).
  std::vector<torch::Tensor> BackboneParameters() const;
  std::vector<torch::Tensor> OtherParameters() const;
  model::CheckpointParts Parts() const;
  // Loads every part from a model checkpoint (tbp init-checkpoint / tbp train output).
  Status Load(const std::string& checkpoint);

 private:
  struct PathNode;
  TrainableModel() = default;
  Status OpenPath(const GraphConfig& config, const std::string& checkpoint, std::optional<c10::Device> device);

  ModelSpec spec_;
  c10::Device device_{c10::DeviceType::CPU};
  bool autocast_ = false;  // executor.precision BF16 on a CUDA device
  RunParams params_;
  std::string input_stream_;                                     // the decoder's output: what ModelInputs fill
  std::vector<PathNode> path_;                                   // topological order
  std::vector<std::pair<std::string, model::ModulePtr>> parts_;  // path order
};

}  // namespace tbp::train
