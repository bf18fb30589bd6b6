// NCCL's process group for the collectives on a rank's GPU tensors (Distributed::BindDevice):
// c10d's ProcessGroupNCCL from the torch wheel's LibTorch, which only the CUDA configuration
// has. Its own unit so that the NCCL code is in one file of the CUDA compile check and the
// handle (distributed.h) is the same in both builds; in the default build Connect refuses.
//
//   Timeouts   Distributed waits for each collective with its own timeout and names a lost
//              peer from the heartbeats; NCCL's watchdog gets a longer one, so that it is not
//              the one that reports. Its asynchronous error handling is off unless
//              TORCH_NCCL_ASYNC_ERROR_HANDLING says otherwise: the watchdog would otherwise take
//              the process down on a peer's failure before the named error is printed.
//   Set-up     the group's communicator is made at Connect (every rank at once), so that a
//              rank without its GPU fails at set-up rather than at the first collective.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <torch/csrc/distributed/c10d/Store.hpp>
#include <torch/csrc/distributed/c10d/Work.hpp>

#include <chrono>
#include <memory>
#include <vector>

#include "core/distributed/launch_environment.h"
#include "core/status.h"

namespace tbp::dist {

// The collectives Distributed runs on CUDA tensors. Each call starts one collective on a
// one-tensor list and returns its work, which the caller waits for.
class DeviceCollectives {
 public:
  virtual ~DeviceCollectives() = default;
  virtual c10::intrusive_ptr<c10d::Work> AllReduceSum(std::vector<at::Tensor>& one) = 0;
  virtual c10::intrusive_ptr<c10d::Work> Broadcast(std::vector<at::Tensor>& one, int root) = 0;
  // Ends the pending collectives of every rank now (a rank that failed on its own).
  virtual void Abort() = 0;
};

// NCCL's group of the job `env` describes on this rank's `device`, meeting in `store` (a
// connection of its own). `timeout` is Distributed's. Errors: no NCCL in this build; the
// group or its communicator not formed (NCCL's message).
StatusOr<std::unique_ptr<DeviceCollectives>> ConnectNccl(const c10::intrusive_ptr<c10d::Store>& store,
                                                         const LaunchEnvironment& env, c10::Device device,
                                                         std::chrono::milliseconds timeout);

}  // namespace tbp::dist
