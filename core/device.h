// Where a graph's model runs: the executor's `device` ("cpu", "cuda" or "cuda:N") read and
// checked against this build and this machine. Its own unit because BuildGraph, the runtime,
// the trainer and the benches all resolve the same text the same way, and because the answer
// differs between the default build (no CUDA at all) and the CUDA configuration (docs/gpu.md).
#pragma once

#include <c10/core/Device.h>

#include <string>

#include "core/node.h"
#include "core/status.h"

namespace tbp {

// True in the CUDA configuration (-DTBP_CUDA=ON), whether or not this machine has a GPU.
bool BuildHasCuda();

// The device `text` names, or an error that quotes it:
//   - not one of cpu, cuda, cuda:N;
//   - cuda in a build without CUDA ("this build of tbp has no CUDA", with how to get one);
//   - cuda where no device is visible, or cuda:N past the visible count (CUDA_VISIBLE_DEVICES
//     is honoured: N counts the visible devices, as LibTorch does).
// "cuda" means the first visible device.
StatusOr<c10::Device> ResolveDevice(const std::string& text);

// The RunParams key that carries a run's resolved device ("cpu", "cuda:0") to every node's
// Open: the runtime and the trainer set it from executor.device.
inline constexpr const char* kRunDeviceParam = "device";

// The device of the run `params` belong to; the CPU when the key is unset (a node that a test
// opens by hand). The text was resolved before it was set, so it is not checked again.
c10::Device RunDevice(const RunParams& params);

}  // namespace tbp
