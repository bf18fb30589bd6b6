// Bindings that several nodes' contracts share (core/port_types.h): the X and Y of a BEV grid.
#pragma once

#include "core/port_types.h"
#include "geometry/bev_grid_options.h"

namespace tbp::stages {

// X and Y, the grid's rows and columns, for a grid the options describe (left free otherwise).
inline void BindGrid(const BevGridOptions& options, ContractBinding* binding) {
  if (!(options.resolution() > 0 && options.x_max() > options.x_min() && options.y_max() > options.y_min())) return;
  const geometry::BevGrid grid = geometry::BevGridFrom(options);
  binding->dims["X"] = grid.rows();
  binding->dims["Y"] = grid.cols();
}

// A camera packet's calibration after a GatherNode: N cameras, any float dtype.
inline constexpr const char* kCameraCalibration =
    "intrinsics: any[N, 3, 3]; sensor_to_ego: any[N, 4, 4]; ego_to_global: any[N, 4, 4]";

// "feat0: compute[<lead>C, H0, W0]; ...": the feature levels [first, first + count).
inline std::string FeatureLevels(int first, int count, const std::string& lead) {
  std::string text;
  for (int l = first; l < first + count; ++l) {
    const std::string n = std::to_string(l);
    text += (text.empty() ? "" : "; ") + ("feat" + n + ": compute[" + lead + "C, H" + n + ", W" + n + "]");
  }
  return text;
}

}  // namespace tbp::stages
