// MsDeformAttn on CUDA tensors: the CUDA kernels (ms_deform_attn_cuda.cu) behind a
// torch::autograd::Function. Its own header because only the CUDA configuration
// (-DTBP_CUDA=ON, which defines TBP_WITH_CUDA) builds the definition (ms_deform_attn_cuda.cc);
// in the default build deformable_attention.cc defines it as an error saying so, so callers
// need no #ifdef.
//
// Contract: deformable_attention.h's, with every tensor on one CUDA device, float32 or
// float64. The output and the gradients are on that device; the work is enqueued on the
// current CUDA stream of that device. Determinism: the forward, grad wrt the locations and grad
// wrt the weights are bit-deterministic; grad wrt value is not (atomicAdd order, see
// ms_deform_attn_cuda_launch.h), and the backward calls at::globalContext()
// .alertNotDeterministic, so a caller that asked LibTorch for deterministic algorithms gets
// an error (or a warning with warn_only) instead of silently varying gradients.
// MsDeformAttnImpl kFused and kNaive on CUDA tensors come here (the CPU loops cannot read
// device memory); kReference stays on grid_sample, which LibTorch runs on CUDA.
#pragma once

#include <torch/torch.h>

#include "model/attention/deformable_attention.h"

namespace tbp::model {

at::Tensor MsDeformAttnCuda(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                            const at::Tensor& sampling_locations, const at::Tensor& attention_weights);

}  // namespace tbp::model
