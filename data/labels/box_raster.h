// Boxes -> BEV instance map for one frame (docs/evaluation.md).
//
// Keeps boxes whose category contains "vehicle" and, when filtering invisible vehicles,
// whose visibility level is not 1. Each box's 4 bottom corners, in the frame's yaw-only
// ego coordinates, go onto the label lattice (BevAxis::Lattice) and cv::fillPoly fills
// interior plus boundary pixels with the instance id; later boxes overwrite earlier ones.
// Ids come from `ids`: a token seen for the first time gets size + 1.
#pragma once

#include <map>
#include <string>

#include <opencv2/core.hpp>

#include "data/labels/label_types.h"
#include "geometry/bev_grid.h"

namespace tbp::labels {

using InstanceIds = std::map<std::string, int>;

bool CountsAsVehicle(const LabelBox& box, bool filter_invisible);

// Returns an int32 cv::Mat [rows, cols], 0 = background.
cv::Mat RasterizeInstances(const LabelFrame& frame, const geometry::BevGrid& grid, bool filter_invisible,
                           InstanceIds* ids);

}  // namespace tbp::labels
