// Labels for the samples of a loaded nuScenes root: turns a sample's window into the
// frames label_builder.h needs, and finds the map expansion of its location.
//
// The window is the sample's T+1 past key frames (ending with it) and T' future ones
// (data/nuscenes/windows.h); its labels are the present frame and the future frames,
// F = 1 + T'. Visibility levels "v0-40" .. "v80-100" become 1 .. 4; an annotation without
// a visibility token counts as fully visible (level 4).
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/status.h"
#include "data/labels/label_builder.h"
#include "data/labels/map_expansion.h"
#include "data/nuscenes/database.h"
#include "data/nuscenes/windows.h"

namespace tbp::labels {

// 1..4 for the nuScenes visibility levels; 4 for "".
int VisibilityLevel(std::string_view level);

// The frames of `window` (past then future) with their LIDAR_TOP ego poses and boxes.
std::vector<LabelFrame> WindowFrames(const nuscenes::Database& db, const nuscenes::Window& window);

// Map expansions by location, loaded once each; thread-safe.
class MapCache {
 public:
  explicit MapCache(std::string dataroot) : dataroot_(std::move(dataroot)) {}
  // maps/expansion/<location>.json of the sample's log.
  StatusOr<std::shared_ptr<const MapLayers>> ForSample(const nuscenes::Database& db, nuscenes::Row sample);

 private:
  std::string dataroot_;
  std::mutex mutex_;
  std::map<std::string, std::shared_ptr<const MapLayers>> loaded_;
};

}  // namespace tbp::labels
