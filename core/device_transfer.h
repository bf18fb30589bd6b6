// Moving tensors between the host and a run's device (core/device.h), in the few ways the graph
// does it (docs/gpu.md, "where tensors live"):
//   - decoded data is pinned when the run is on a GPU, and a model node uploads it
//     asynchronously (ToDevice);
//   - model tensors then stay on the device from node to node;
//   - sinks (post-processing, metrics, dumps, pictures) read host copies (OnHost, ToHost).
// Its own unit so that the nodes, the trainer and the benches move data the same way, and so
// that the CUDA-only calls (pinning, synchronising) are in one file of the CUDA compile check.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <cstdint>

#include "core/packet.h"

namespace tbp {

// `tensor` on `device`: a CPU tensor bound for a GPU is copied from page-locked memory without
// blocking the host (pinned first when it is not already), anything else is `.to(device)`; the
// tensor itself when it is already there.
at::Tensor ToDevice(const at::Tensor& tensor, c10::Device device);

// `tensor` on the host (itself when it is there already; a blocking copy otherwise).
at::Tensor ToHost(const at::Tensor& tensor);

// What a sink reads: `packet` itself when every tensor is on the host, else a copy whose
// tensors are host copies (meta, specs, message and failure shared).
PacketPtr OnHost(const PacketPtr& packet);

// Waits until `device` has finished the work queued on it, so that a node's latency is its
// work and not its kernel launches (the profiler, docs/engine.md). Nothing to wait for on a CPU.
void SynchronizeDevice(c10::Device device);

// The most bytes LibTorch's CUDA allocator held for tensors on `device` at once since the last
// reset (its cache around them not counted), for the run's profile; 0 on a CPU.
int64_t PeakDeviceMemoryBytes(c10::Device device);
void ResetPeakDeviceMemory(c10::Device device);

}  // namespace tbp
