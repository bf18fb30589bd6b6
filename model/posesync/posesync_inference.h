// PoseSyncInference: PoseSyncEncoder's forward for eval mode without autograd, computed so
// that the paper-size encoder runs near the machine's matrix-multiply rate.
//
//   Same contract and the same function as PoseSyncEncoderImpl::forward (posesync_encoder.h):
//   outputs equal the module's to float rounding (tests/posesync/posesync_inference_test.cc
//   holds them together, tbp bench's `paper` program checks the full size).
//   How: after the one full-grid step of each layer (the self-attention's value projection,
//   which every query's samples read), everything else a layer does is per query, so it runs
//   over chunks of at most `chunk` queries (at least four per thread): one chunk's temporaries stay in cache instead of
//   [X*Y, C]-sized tensors being allocated, zero-filled and page-faulted in per operation.
//   Linears go through oneDNN (model/kernels/dense.h) with the residual add fused into the
//   multiply; sampling, softmax and LayerNorm are the ISA-dispatched kernels of
//   model/kernels/vector_kernels.h. A camera samples only the queries it sees, as in the
//   module. Chunks are shared dynamically among the LibTorch intra-op threads.
//   Weights are read from the encoder at every call (nothing packed that could go stale).
//   Memory: per call in flight, a workspace of about 3 [X*Y, C] float maps plus the camera
//   values and per-thread chunk buffers; workspaces are kept and reused by later calls.
//   Concurrency: Forward may be called from several threads at once (each takes its own
//   workspace).
#pragma once

#include <torch/torch.h>

#include <memory>
#include <mutex>
#include <vector>

#include "model/names/model_namespace.h"

namespace tbp::model {

class PoseSyncEncoderImpl;

class PoseSyncInference {
 public:
  // The encoder must outlive this object; chunk = the most queries per chunk (> 0).
  PoseSyncInference(const PoseSyncEncoderImpl& encoder, int64_t chunk);
  ~PoseSyncInference();

  // feats L levels [B, N, C, h_l, w_l], ref_cam [B, N, X*Y, D, 2], mask [B, N, X*Y, D] -> bev
  // [B, C, X, Y], as PoseSyncEncoderImpl::forward.
  torch::Tensor Forward(const std::vector<torch::Tensor>& feats, const torch::Tensor& ref_cam,
                        const torch::Tensor& mask) const;

 private:
  struct Workspace;
  std::unique_ptr<Workspace> Acquire() const;
  void Release(std::unique_ptr<Workspace> workspace) const;

  const PoseSyncEncoderImpl& encoder_;
  int64_t chunk_;
  mutable std::mutex mutex_;
  mutable std::vector<std::unique_ptr<Workspace>> idle_;
};

}  // namespace tbp::model
