// Checks of the files the tables reference (docs/data.md).
//
// Contract:
//  - RelativePathProblem: empty when `filename` is a non-empty relative path with no ".."
//    component (no leading '/', no root name); else the reason. Lexical on purpose: real
//    setups symlink samples/ or sweeps/ to another disk, so links inside the dataroot are
//    followed, and resolving them would reject legitimate roots. nuScenes never writes
//    "..", so refusing every ".." costs nothing and leaves no way out of the dataroot.
//  - DataFilePath: <dataroot>/<filename> when RelativePathProblem has nothing to say; else
//    InvalidArgument "filename '<filename>': <problem>". Every reader of a table's file names
//    goes through it (the source and decode nodes, the trainer, labels, pictures), so a
//    table cannot make any command read outside the dataroot.
//  - CheckFiles reports, for every map.filename and sample_data.filename: an unsafe path
//    (as above), a missing file, and an empty camera image (a 0-byte JPEG cannot decode).
//    Field is "filename". Also: if lidarseg.json or panoptic.json exists, every category
//    needs `index` (as the devkit does).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

std::optional<std::string> RelativePathProblem(std::string_view filename);
StatusOr<std::string> DataFilePath(const std::string& dataroot, std::string_view filename);

void CheckFiles(const std::string& dataroot, const std::string& version, const Tables& t, const TableIndex& index,
                std::vector<Problem>* problems);

}  // namespace tbp::nuscenes
