// Checks of the files the tables reference (docs/data.md).
//
// Contract:
//  - RelativePathProblem: empty when `filename` is a non-empty relative path that stays
//    inside the dataroot lexically (no leading '/', no root name, no ".." that climbs above
//    the root); else the reason. Lexical on purpose: real setups symlink samples/ or
//    sweeps/ to another disk, so resolving links would reject legitimate roots.
//  - CheckFiles reports, for every map.filename and sample_data.filename: an unsafe path
//    (as above), a missing file, and an empty camera image (a 0-byte JPEG cannot decode).
//    Field is "filename". Also: if lidarseg.json or panoptic.json exists, every category
//    needs `index` (as the devkit does).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

std::optional<std::string> RelativePathProblem(std::string_view filename);

void CheckFiles(const std::string& dataroot, const std::string& version, const Tables& t, const TableIndex& index,
                std::vector<Problem>* problems);

}  // namespace tbp::nuscenes
