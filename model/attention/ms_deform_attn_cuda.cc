// The LibTorch side of the CUDA MsDeformAttn (ms_deform_attn_cuda.h): argument checks, the
// autograd Function, device and stream selection, dtype dispatch. Compiled only in the CUDA
// configuration (TBP_WITH_CUDA); the kernels themselves are torch-free in
// ms_deform_attn_cuda.cu, so this is the one unit that joins the two worlds.
#include "model/attention/ms_deform_attn_cuda.h"

#include <ATen/Context.h>
#include <ATen/Dispatch.h>
#include <ATen/cuda/CUDAContext.h>
#include <c10/cuda/CUDAGuard.h>

#include <string>
#include <vector>

#include "model/attention/ms_deform_attn_cuda_launch.h"

namespace tbp::model {
namespace {

namespace math = ms_deform_math;

math::LevelTable LevelTableOf(const std::vector<int64_t>& flat_shapes) {
  const int64_t levels = static_cast<int64_t>(flat_shapes.size() / 2);
  TORCH_CHECK(levels <= math::kMaxLevels, "MsDeformAttn (CUDA): at most ", math::kMaxLevels, " levels, got ", levels);
  return math::MakeLevelTable(flat_shapes.data(), levels);
}

math::Dims DimsOf(const at::Tensor& value, const at::Tensor& loc) {
  return {value.size(0), value.size(1), value.size(2), value.size(3), loc.size(1), loc.size(4)};
}

void RaiseIfFailed(const std::string& error) { TORCH_CHECK(error.empty(), "MsDeformAttn (CUDA): ", error); }

class MsDeformAttnCudaFunction : public torch::autograd::Function<MsDeformAttnCudaFunction> {
 public:
  static at::Tensor forward(torch::autograd::AutogradContext* ctx, const at::Tensor& value, const at::Tensor& loc,
                            const at::Tensor& attn, std::vector<int64_t> flat_shapes) {
    const c10::cuda::CUDAGuard device_guard(value.device());
    const at::Tensor v = value.contiguous(), s = loc.contiguous(), a = attn.contiguous();
    ctx->saved_data["shapes"] = flat_shapes;
    ctx->save_for_backward({v, s, a});
    const math::Dims dims = DimsOf(v, s);
    const math::LevelTable levels = LevelTableOf(flat_shapes);
    at::Tensor out = at::empty({dims.batch, dims.num_query, dims.heads * dims.channels}, v.options());
    const cudaStream_t stream = at::cuda::getCurrentCUDAStream();
    AT_DISPATCH_FLOATING_TYPES(v.scalar_type(), "ms_deform_attn_cuda_fwd", [&] {
      const math::ForwardArgs<scalar_t> args{dims,
                                             levels,
                                             v.data_ptr<scalar_t>(),
                                             s.data_ptr<scalar_t>(),
                                             a.data_ptr<scalar_t>(),
                                             out.data_ptr<scalar_t>()};
      RaiseIfFailed(math::LaunchMsDeformAttnForward<scalar_t>(args, stream));
    });
    return out;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grads) {
    at::globalContext().alertNotDeterministic("MsDeformAttn (CUDA) backward: grad wrt value sums by atomicAdd");
    const auto saved = ctx->get_saved_variables();
    const at::Tensor &v = saved[0], &s = saved[1], &a = saved[2];
    const c10::cuda::CUDAGuard device_guard(v.device());
    const at::Tensor go = grads[0].contiguous();
    const math::Dims dims = DimsOf(v, s);
    const math::LevelTable levels = LevelTableOf(ctx->saved_data["shapes"].toIntVector());
    at::Tensor gv = at::zeros_like(v);  // scatter target: must start at zero
    at::Tensor gs = at::empty_like(s);  // every element written by the kernel
    at::Tensor ga = at::empty_like(a);
    const cudaStream_t stream = at::cuda::getCurrentCUDAStream();
    AT_DISPATCH_FLOATING_TYPES(v.scalar_type(), "ms_deform_attn_cuda_bwd", [&] {
      const math::BackwardArgs<scalar_t> args{dims,
                                              levels,
                                              v.data_ptr<scalar_t>(),
                                              s.data_ptr<scalar_t>(),
                                              a.data_ptr<scalar_t>(),
                                              go.data_ptr<scalar_t>(),
                                              gv.data_ptr<scalar_t>(),
                                              gs.data_ptr<scalar_t>(),
                                              ga.data_ptr<scalar_t>()};
      RaiseIfFailed(math::LaunchMsDeformAttnBackward<scalar_t>(args, stream));
    });
    return {gv, gs, ga, at::Tensor()};
  }
};

}  // namespace

at::Tensor MsDeformAttnCuda(const at::Tensor& value, const SpatialShapes& spatial_shapes,
                            const at::Tensor& sampling_locations, const at::Tensor& attention_weights) {
  CheckMsDeformAttnArgs(value, spatial_shapes, {}, sampling_locations, attention_weights);
  TORCH_CHECK(value.is_cuda(), "MsDeformAttnCuda: value must be a CUDA tensor, got one on ", value.device());
  std::vector<int64_t> flat;
  for (const auto& [h, w] : spatial_shapes) {
    flat.push_back(h);
    flat.push_back(w);
  }
  return MsDeformAttnCudaFunction::apply(value, sampling_locations, attention_weights, flat);
}

}  // namespace tbp::model
