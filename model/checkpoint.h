// One checkpoint file for the whole model.
//
//   Format   A zip-format torch.save file holding one flat dict name -> tensor, written by
//            model/backbone/state_dict_io (Python reads it with torch.load(path)). Names are
//            "<part>.<module state_dict name>", part a registered model part's name
//            (ModelPartRegistry::PartNames: the built-in nodes' and the loaded plugins').
//   Writing  WriteCheckpoint writes <path>.tmp then renames it, so a reader never sees half a
//            file; parts are written in the order given.
//   Loading  LoadCheckpointPart copies the "<part>." tensors into the module, or nothing:
//            every missing, unexpected or mis-shaped tensor of that part is named, and so is
//            every key whose prefix is no known part. Errors start with the file's path.
//   Devices  the file holds host tensors whichever device the modules are on (a checkpoint a
//            GPU run wrote loads on a CPU, and back); loading copies into the module's own
//            parameters and buffers wherever they live (LoadStateDict: copy_ under
//            NoGradGuard), so a module on a GPU stays there with its tensors' identities, which
//            an optimiser holding them relies on.
#pragma once

#include <torch/torch.h>

#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "model/backbone/state_dict_io.h"
#include "model/names/model_namespace.h"

namespace tbp::model {

using CheckpointParts = std::vector<std::pair<std::string, const torch::nn::Module*>>;

Status WriteCheckpoint(const std::string& path, const CheckpointParts& parts);

// The file's tensors (cached per path and modification time, so five nodes opening one
// checkpoint parse it once).
StatusOr<std::shared_ptr<const NamedTensors>> ReadCheckpoint(const std::string& path);

Status LoadCheckpointPart(torch::nn::Module& module, const std::string& path, const std::string& part);

}  // namespace tbp::model
