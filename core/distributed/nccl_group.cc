// NCCL's process group behind DeviceCollectives (core/distributed/nccl_group.h).
#include "core/distributed/nccl_group.h"

#ifdef TBP_WITH_CUDA
// The wheel's torch target defines USE_C10D_NCCL; the header is empty without it.
#ifndef USE_C10D_NCCL
#define USE_C10D_NCCL
#endif
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>

#include <cstdlib>
#endif

namespace tbp::dist {

#ifdef TBP_WITH_CUDA
namespace {

// How much longer than Distributed's own wait NCCL's watchdog gives a collective: enough for
// the wait to fail, the heartbeats to be read (2.5 s) and the error to be reported.
constexpr std::chrono::milliseconds kWatchdogMargin{60000};

class NcclCollectives : public DeviceCollectives {
 public:
  explicit NcclCollectives(c10::intrusive_ptr<c10d::ProcessGroupNCCL> group) : group_(std::move(group)) {}
  ~NcclCollectives() override {
    // An orderly end: the communicators are released before the CUDA context goes.
    if (group_) group_->shutdown();
  }

  c10::intrusive_ptr<c10d::Work> AllReduceSum(std::vector<at::Tensor>& one) override { return group_->allreduce(one); }

  c10::intrusive_ptr<c10d::Work> Broadcast(std::vector<at::Tensor>& one, int root) override {
    c10d::BroadcastOptions options;
    options.rootRank = root;
    return group_->broadcast(one, options);
  }

  void Abort() override {
    if (!group_) return;
    group_->abort();
    group_.reset();
  }

 private:
  c10::intrusive_ptr<c10d::ProcessGroupNCCL> group_;
};

}  // namespace

StatusOr<std::unique_ptr<DeviceCollectives>> ConnectNccl(const c10::intrusive_ptr<c10d::Store>& store,
                                                         const LaunchEnvironment& env, c10::Device device,
                                                         std::chrono::milliseconds timeout) {
  // Read by the group's constructor; a value the user set wins.
  setenv("TORCH_NCCL_ASYNC_ERROR_HANDLING", "0", /*overwrite=*/0);
  try {
    auto options = c10d::ProcessGroupNCCL::Options::create();
    options->timeout = timeout + kWatchdogMargin;
    options->group_name = "tbp";
    auto group_store = c10::make_intrusive<c10d::PrefixStore>("tbp/nccl", store);
    auto group = c10::make_intrusive<c10d::ProcessGroupNCCL>(group_store, env.rank, env.world_size, options);
    group->eagerConnectSingleDevice(device);
    return std::unique_ptr<DeviceCollectives>(std::make_unique<NcclCollectives>(std::move(group)));
  } catch (const std::exception& e) {
    return InternalError(StrCat() << env.Describe() << ": NCCL's process group on " << device
                                  << " did not form: " << e.what());
  }
}

#else

StatusOr<std::unique_ptr<DeviceCollectives>> ConnectNccl(const c10::intrusive_ptr<c10d::Store>&,
                                                         const LaunchEnvironment& env, c10::Device device,
                                                         std::chrono::milliseconds) {
  return FailedPreconditionError(StrCat() << env.Describe() << ": collectives on " << device
                                          << " need NCCL, which only the CUDA configuration has (docs/gpu.md)");
}

#endif

}  // namespace tbp::dist
