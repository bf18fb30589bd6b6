// Decoding every camera image of a root: what `tbp check --images` adds to the format checks
// (off by default, since trainval's 1.2 million images take hours).
//
// Contract: CheckImages reads each camera sample_data file with the reader the runs use
// (data/images/image_file.h) on `threads` threads (0 = all cores) and reports each one a run
// would fail on (truncated, undecodable) as a Problem (sample_data, token, "filename").
// Files CheckFiles already reports (unsafe names, missing or empty files) are skipped, so
// no problem is reported twice. `on_image(failed)` is called once per image, from any thread.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "data/nuscenes/problem.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

// The sample_data rows of camera images, key frames and sweeps, in table order.
std::vector<size_t> CameraImageRows(const Tables& t, const TableIndex& index);

void CheckImages(const std::string& dataroot, const Tables& t, const std::vector<size_t>& rows, int threads,
                 const std::function<void(bool failed)>& on_image, std::vector<Problem>* problems);

}  // namespace tbp::nuscenes
