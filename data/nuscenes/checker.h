// CheckDataset: the format checker behind `tbp check`, replacing the devkit's
// load-time checks (docs/data.md), which cannot run here.
//
// Contract: returns every problem found, in this order: table files and field types
// (table_loader.h), empty/duplicate tokens (table_index.h), table consistency
// (consistency_checks.h), referenced files (file_checks.h), and splits.json when there is one
// (it must parse, and its splits must name scenes of the scene table; table "splits.json",
// token the split). An empty result means the root is clean. It never stops at the first
// problem and works on roots that Database::Load rejects: it checks the tolerant typed rows,
// not the Database. `summary`, when given, receives the row counts of what was checked, with
// the sample_data split into key frames and sweeps (all zero when the tables did not load).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "data/nuscenes/problem.h"

namespace tbp::nuscenes {

struct CheckSummary {
  int64_t scenes = 0, samples = 0, annotations = 0;
  int64_t key_frames = 0;  // sample_data with is_key_frame true
  int64_t sweeps = 0;      // the other sample_data
};

std::vector<Problem> CheckDataset(const std::string& dataroot, const std::string& version);

// With `images`, CheckDataset also decodes every camera image (image_checks.h), after the
// other checks: `on_images` gets their count first, `on_image` is called per image.
struct ImageCheckOptions {
  bool images = false;
  int threads = 0;  // 0 = all cores
  std::function<void(int64_t count)> on_images;
  std::function<void(bool failed)> on_image;
};
std::vector<Problem> CheckDataset(const std::string& dataroot, const std::string& version,
                                  const ImageCheckOptions& options, CheckSummary* summary = nullptr);

}  // namespace tbp::nuscenes
