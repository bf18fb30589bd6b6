// Launchers of the CUDA kernels of MsDeformAttn (ms_deform_attn_cuda.cu), on raw device
// pointers and a stream. Its own header so that the LibTorch side (ms_deform_attn_cuda.cc,
// g++) and the kernels (nvcc) meet on plain types: no LibTorch here, only the CUDA runtime's
// stream type.
//
// Determinism
//   forward     deterministic: each output element is summed by one thread in a fixed order.
//   backward    grad_loc and grad_attn are deterministic (one thread per sample writes each,
//               its channel loop in a fixed order). grad_value is NOT bit-deterministic: many
//               samples scatter into the same value element with atomicAdd, and the order in
//               which the atomics land varies from run to run, so float (and double) rounding
//               varies in the last bits. The result equals the sequential sum up to rounding.
//
// T is float or double (the instantiations in the .cu). Every function returns an empty string
// on success, else a message naming the kernel and the CUDA error (the caller raises it). They
// only enqueue work on `stream`: no synchronisation, so an error raised while the kernel runs
// shows up at the next synchronising call, as with any CUDA kernel.
#pragma once

#include <cuda_runtime_api.h>

#include <string>

#include "model/attention/ms_deform_attn_math.h"

namespace tbp::model::ms_deform_math {

// args.out: [B, Q, H·D], every element written.
template <typename T>
std::string LaunchMsDeformAttnForward(const ForwardArgs<T>& args, cudaStream_t stream);

// args.grad_value must be zeroed by the caller (it is accumulated into); grad_loc and grad_attn
// are fully written.
template <typename T>
std::string LaunchMsDeformAttnBackward(const BackwardArgs<T>& args, cudaStream_t stream);

}  // namespace tbp::model::ms_deform_math
