// A rank's GPU under torchrun (core/distributed/rank_device.h).
#include "core/distributed/rank_device.h"

#ifdef TBP_WITH_CUDA
#include <c10/cuda/CUDAFunctions.h>
#endif

namespace tbp::dist {
namespace {

std::string Quoted(const std::string& text) { return "executor.device '" + text + "'"; }

std::string GpuCount(int64_t n) { return StrCat() << n << " visible GPU" << (n == 1 ? "" : "s"); }

// "WORLD_SIZE 2", or on a machine of a bigger job "LOCAL_WORLD_SIZE 2 (WORLD_SIZE 4)".
std::string RanksHere(const LaunchEnvironment& env) {
  if (env.local_world_size == env.world_size) return StrCat() << "WORLD_SIZE " << env.world_size;
  return StrCat() << "LOCAL_WORLD_SIZE " << env.local_world_size << " (WORLD_SIZE " << env.world_size << ")";
}

}  // namespace

StatusOr<c10::Device> RankDevice(const std::string& text, c10::Device resolved, const LaunchEnvironment& env,
                                 int64_t visible_gpus) {
  if (!resolved.is_cuda() || !env.distributed()) return resolved;
  if (env.local_world_size > visible_gpus) {
    return InvalidArgumentError(StrCat() << Quoted(text) << ": " << RanksHere(env) << " but " << GpuCount(visible_gpus)
                                         << ": NCCL needs one GPU per rank (start at most " << visible_gpus
                                         << " rank(s) per machine, torchrun --nproc_per_node, or train on the CPU: "
                                         << "--device cpu)");
  }
  const auto mine = static_cast<c10::DeviceIndex>(env.local_rank);
  if (text == "cuda") return c10::Device(c10::DeviceType::CUDA, mine);
  if (resolved.index() != mine) {
    return InvalidArgumentError(StrCat() << Quoted(text) << " under torchrun names GPU " << int{resolved.index()}
                                         << " for every rank, but this rank is LOCAL_RANK " << env.local_rank << " ("
                                         << env.Describe() << "): use 'cuda', which gives each rank cuda:LOCAL_RANK");
  }
  return resolved;
}

void MakeDeviceCurrent(c10::Device device) {
#ifdef TBP_WITH_CUDA
  if (device.is_cuda()) c10::cuda::set_device(device.index());
#else
  (void)device;
#endif
}

}  // namespace tbp::dist
