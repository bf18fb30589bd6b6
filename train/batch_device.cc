// A training batch's move to the run's device (train/batch_device.h).
#include "train/batch_device.h"

#include "core/device_transfer.h"

namespace tbp::train {

void MoveBatchToDevice(Batch* batch, c10::Device device) {
  if (device.is_cpu()) return;
  batch->inputs.images = ToDevice(batch->inputs.images, device);
  for (torch::Tensor* target : {&batch->segmentation, &batch->centerness, &batch->offset, &batch->flow, &batch->hdmap})
    *target = ToDevice(*target, device);
}

}  // namespace tbp::train
