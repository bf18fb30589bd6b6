// Host <-> device moves of the graph's tensors (core/device_transfer.h).
#include "core/device_transfer.h"

#include <ATen/ATen.h>

#include <memory>

#ifdef TBP_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
#endif

namespace tbp {

at::Tensor ToDevice(const at::Tensor& tensor, c10::Device device) {
  if (!tensor.defined() || tensor.device() == device) return tensor;
  if (device.is_cuda() && tensor.is_cpu()) {
    // The caching host allocator keeps a pinned block alive until the copy that reads it has
    // finished, so the source may be released as soon as this returns.
    const at::Tensor pinned = tensor.is_pinned() ? tensor : tensor.pin_memory();
    return pinned.to(device, /*non_blocking=*/true);
  }
  return tensor.to(device);
}

at::Tensor ToHost(const at::Tensor& tensor) {
  if (!tensor.defined() || tensor.is_cpu()) return tensor;
  return tensor.cpu();
}

PacketPtr OnHost(const PacketPtr& packet) {
  bool all_on_host = true;
  for (const NamedTensor& t : packet->tensors) all_on_host = all_on_host && (!t.tensor.defined() || t.tensor.is_cpu());
  if (all_on_host) return packet;
  auto copy = std::make_shared<Packet>(*packet);
  for (NamedTensor& t : copy->tensors) t.tensor = ToHost(t.tensor);
  return copy;
}

void SynchronizeDevice(c10::Device device) {
#ifdef TBP_WITH_CUDA
  if (device.is_cuda()) c10::cuda::device_synchronize();
#else
  (void)device;
#endif
}

int64_t PeakDeviceMemoryBytes(c10::Device device) {
#ifdef TBP_WITH_CUDA
  if (device.is_cuda()) {
    const auto stats = c10::cuda::CUDACachingAllocator::getDeviceStats(device.index());
    return stats.allocated_bytes[static_cast<size_t>(c10::CachingAllocator::StatType::AGGREGATE)].peak;
  }
#endif
  (void)device;
  return 0;
}

void ResetPeakDeviceMemory(c10::Device device) {
#ifdef TBP_WITH_CUDA
  if (device.is_cuda()) c10::cuda::CUDACachingAllocator::resetPeakStats(device.index());
#endif
  (void)device;
}

}  // namespace tbp
