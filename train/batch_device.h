// A training batch on the run's device (trainer.h "Device"): the loader collates on the host,
// and the trainer and validation move the batch here before the model path. Its own unit
// because both passes move the same tensors, and because which tensors go is a decision: the
// images, which the model computes with, and the targets, which the losses compare on the
// device; calibration and the BEV frames stay on the host, where the graph's nodes read them
// (as matrices) and whence each node moves what it computes with, as in a GPU run of the graph.
#pragma once

#include <c10/core/Device.h>

#include "train/training_example.h"

namespace tbp::train {

// Moves `batch`'s images and targets to `device` (pinned, asynchronous: core/device_transfer.h);
// nothing on the CPU.
void MoveBatchToDevice(Batch* batch, c10::Device device);

}  // namespace tbp::train
