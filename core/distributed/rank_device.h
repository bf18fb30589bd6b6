// Which GPU a rank of a torchrun job computes on, for the executor device every rank was given
// (`tbp train --device`, docs/gpu.md). Its own unit because the rule is a pure function of the
// launcher's variables and the machine's GPU count, tested without a GPU, and because making a
// device current is CUDA-configuration code (tbp_cuda_check_sources).
#pragma once

#include <c10/core/Device.h>

#include <cstdint>
#include <string>

#include "core/distributed/launch_environment.h"
#include "core/status.h"

namespace tbp::dist {

// The device this process computes on, for the executor device `text` that ResolveDevice
// (core/device.h) turned into `resolved`, in the job `env` describes, on a machine where this
// process sees `visible_gpus` CUDA devices. torchrun starts every rank with the same command
// line, so one device text must give each rank of a machine its own GPU:
//   - the CPU, or one process (WORLD_SIZE 1): `resolved` as it is;
//   - a GPU for more ranks on this machine (LOCAL_WORLD_SIZE) than it has visible GPUs:
//     InvalidArgument "WORLD_SIZE 2 but 1 visible GPU: NCCL needs one GPU per rank" (NCCL
//     refuses two ranks on one GPU), on every rank alike, before any process group is made;
//   - "cuda": cuda:LOCAL_RANK;
//   - "cuda:N": N only where it is this rank's LOCAL_RANK (a launcher script that spells each
//     rank's GPU out); any other N would put every rank of a machine on GPU N, so it is
//     InvalidArgument naming N and LOCAL_RANK.
// Each rank must therefore see all of its machine's GPUs (torchrun's way); a launcher that
// hides all but one GPU from each rank (CUDA_VISIBLE_DEVICES per rank) gets the first error.
StatusOr<c10::Device> RankDevice(const std::string& text, c10::Device resolved, const LaunchEnvironment& env,
                                 int64_t visible_gpus);

// Makes `device` the current CUDA device of this thread (c10::cuda::set_device), so that what
// LibTorch and NCCL create without naming a device lands on this rank's GPU. Nothing on the
// CPU or in a build without CUDA.
void MakeDeviceCurrent(c10::Device device);

}  // namespace tbp::dist
