// Reading, writing and checked loading of state_dicts (name -> tensor).
//
//   File format  A zip-format torch.save file (the default since torch 1.6) holding a dict
//                of tensors, read with torch::pickle_load. Save from Python with
//                    torch.save(dict(model.state_dict()), path)
//                i.e. a plain dict. Module.state_dict() returns an OrderedDict (carrying a
//                `_metadata` attribute), and LibTorch 1.13's unpickler fails on any
//                OrderedDict ("Expected GenericDict but got None"); that, and the legacy
//                non-zip format
//                (_use_new_zipfile_serialization=False), are reported as InvalidArgument with
//                the save call above as the hint. Verified against Debian's torch 1.13 /
//                torchvision 0.14 by tests/backbone/backbone_test.cc. A top-level dict with a
//                "state_dict" or "model" entry that is itself a dict is unwrapped.
//   Loading      LoadStateDict copies every tensor of a module (parameters AND buffers) from
//                the dict, or nothing: when any name is missing, unexpected or mis-shaped
//                (or of another dtype) the module is left untouched and the Status lists
//                EVERY such name.
//   Threading    functions are reentrant; loading into a module must not race its forward.
#pragma once

#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

// Ordered, like a Python state_dict.
using NamedTensors = std::vector<std::pair<std::string, torch::Tensor>>;

struct LoadStateDictOptions {
  // Only file keys starting with `prefix` are considered, with the prefix removed
  // ("img_backbone." to take the backbone out of a BEVFormer checkpoint). Empty: all.
  std::string prefix;
  // File keys (after prefix removal) starting with one of these are skipped silently
  // instead of reported as unexpected (e.g. "fc." for a torchvision classifier head).
  std::vector<std::string> ignore_prefixes;
};

// Parses the bytes of a torch.save'd (zip) file holding a dict of tensors.
StatusOr<NamedTensors> ParseStateDict(const std::vector<char>& bytes, const std::string& what = "state_dict");
StatusOr<NamedTensors> ReadStateDictFile(const std::string& path);

// Writes a dict of tensors that Python's torch.load and ReadStateDictFile read.
Status WriteStateDictFile(const std::string& path, const NamedTensors& tensors);

// The module's parameters and buffers, named as in Python's state_dict (buffers included).
NamedTensors ModuleStateDict(const torch::nn::Module& module);

// Copies `tensors` into `module` (see the contract above). Errors: InvalidArgument whose
// message lists "missing: a, b; unexpected: c; shape mismatch: d (file [..] vs module [..])".
Status LoadStateDict(torch::nn::Module& module, const NamedTensors& tensors, const LoadStateDictOptions& options = {});

// Reads a torchvision ResNet state_dict file (torch.save(dict(resnet.state_dict()), path)) into a
// tbp ResNet (or any module with torchvision names); the classifier's fc.* is skipped.
Status LoadTorchvisionResNet(torch::nn::Module& resnet, const std::string& path);

}  // namespace tbp::model
