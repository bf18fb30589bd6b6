// The trainer's archives (train_state.pt) as host tensors, whichever device trained (trainer.h
// "Device"): a state a GPU wrote resumes on a CPU and back, in the format the CPU always wrote.
// Its own unit because LibTorch's Module::save and Optimizer::save write each tensor where it
// lives, so the host copies are made here, beside the rule that decides when: never when every
// tensor is on the host already (the archive is then Module::save's own, byte for byte).
#pragma once

#include <c10/core/Device.h>
#include <torch/torch.h>

#include <cstddef>

namespace tbp::train {

// Writes `module` into `archive` as Module::save does (the same keys in the same order, the
// children in nested archives of its compilation unit), each tensor a host copy.
void SaveModuleOnHost(const torch::nn::Module& module, torch::serialize::OutputArchive& archive);

// SaveModuleOnHost's walk for a module with tensors off the host, whatever they are on: on a
// host module it writes what Module::save writes (the CPU tests hold it to that).
void WriteModuleAsHostCopies(const torch::nn::Module& module, torch::serialize::OutputArchive& archive);

// Optimizer::save with the state's tensors (exp_avg, exp_avg_sq, max_exp_avg_sq) as host copies;
// the optimizer itself keeps its device tensors.
void SaveOptimizerOnHost(torch::optim::AdamW& optimizer, torch::serialize::OutputArchive& archive);

// Reads `archive` from `size` bytes at `data` for a model on `device`: on the CPU as written
// (host tensors), else with every tensor mapped to `device`, so that Module::load and
// Optimizer::load put the parameters and the state there (Module::load would otherwise swap a
// GPU parameter's data for the file's host tensor).
void LoadArchiveOnto(torch::serialize::InputArchive& archive, const char* data, size_t size, c10::Device device);

}  // namespace tbp::train
