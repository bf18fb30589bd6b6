// The CUDA kernels of MsDeformAttn and their launchers (declared, with the determinism
// statement, in ms_deform_attn_cuda_launch.h). Torch-free: it is compiled by nvcc alone, and
// each thread's arithmetic is ms_deform_attn_math.h's, which the CPU test suite runs against
// the reference. This file only adds the grid, the atomics and the error checks.
#include <cuda_runtime.h>

#include <string>

#include "model/attention/ms_deform_attn_cuda_launch.h"

namespace tbp::model::ms_deform_math {
namespace {

constexpr int kThreadsPerBlock = 256;
// Past this many blocks the kernels loop (grid-stride), so any size fits one launch.
constexpr int64_t kMaxBlocks = int64_t{1} << 20;

template <typename T>
struct TypeName;
template <>
struct TypeName<float> {
  static constexpr const char* value = "float";
};
template <>
struct TypeName<double> {
  static constexpr const char* value = "double";
};

// The backward's scatter into grad_value: many samples share a value element.
template <typename T>
struct AtomicAccumulate {
  __device__ void operator()(T* address, T amount) const { atomicAdd(address, amount); }
};

__device__ inline int64_t FirstIndex() { return static_cast<int64_t>(blockIdx.x) * blockDim.x + threadIdx.x; }
__device__ inline int64_t IndexStride() { return static_cast<int64_t>(blockDim.x) * gridDim.x; }

template <typename T>
__global__ void MsDeformAttnForwardKernel(ForwardArgs<T> args, int64_t total) {
  for (int64_t i = FirstIndex(); i < total; i += IndexStride()) ForwardOutputElement(args, i);
}

template <typename T>
__global__ void MsDeformAttnBackwardKernel(BackwardArgs<T> args, int64_t total) {
  for (int64_t i = FirstIndex(); i < total; i += IndexStride()) BackwardOneSample(args, i, AtomicAccumulate<T>{});
}

unsigned BlocksFor(int64_t total) {
  const int64_t blocks = (total + kThreadsPerBlock - 1) / kThreadsPerBlock;
  return static_cast<unsigned>(blocks < kMaxBlocks ? blocks : kMaxBlocks);
}

// cudaGetLastError both reads and clears the launch error, so the next launch starts clean.
std::string LaunchError(const char* kernel, const char* type) {
  const cudaError_t err = cudaGetLastError();
  if (err == cudaSuccess) return {};
  return std::string(kernel) + "<" + type + "> launch failed: " + cudaGetErrorName(err) + " (" +
         cudaGetErrorString(err) + ")";
}

std::string CheckLevels(const LevelTable& levels, const char* kernel) {
  if (levels.count > 0 && levels.count <= kMaxLevels) return {};
  return std::string(kernel) + ": " + std::to_string(levels.count) + " levels, expected 1.." +
         std::to_string(kMaxLevels);
}

}  // namespace

template <typename T>
std::string LaunchMsDeformAttnForward(const ForwardArgs<T>& args, cudaStream_t stream) {
  const char* kernel = "MsDeformAttnForwardKernel";
  if (std::string bad = CheckLevels(args.levels, kernel); !bad.empty()) return bad;
  const int64_t total = ForwardThreadCount(args.dims);
  if (total == 0) return {};  // a grid of zero blocks is itself a launch error
  MsDeformAttnForwardKernel<T><<<BlocksFor(total), kThreadsPerBlock, 0, stream>>>(args, total);
  return LaunchError(kernel, TypeName<T>::value);
}

template <typename T>
std::string LaunchMsDeformAttnBackward(const BackwardArgs<T>& args, cudaStream_t stream) {
  const char* kernel = "MsDeformAttnBackwardKernel";
  if (std::string bad = CheckLevels(args.levels, kernel); !bad.empty()) return bad;
  const int64_t total = BackwardThreadCount(args.dims, args.levels);
  if (total == 0) return {};
  MsDeformAttnBackwardKernel<T><<<BlocksFor(total), kThreadsPerBlock, 0, stream>>>(args, total);
  return LaunchError(kernel, TypeName<T>::value);
}

template std::string LaunchMsDeformAttnForward<float>(const ForwardArgs<float>&, cudaStream_t);
template std::string LaunchMsDeformAttnForward<double>(const ForwardArgs<double>&, cudaStream_t);
template std::string LaunchMsDeformAttnBackward<float>(const BackwardArgs<float>&, cudaStream_t);
template std::string LaunchMsDeformAttnBackward<double>(const BackwardArgs<double>&, cudaStream_t);

}  // namespace tbp::model::ms_deform_math
