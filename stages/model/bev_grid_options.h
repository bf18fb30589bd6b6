// BevGridOptions (the configs' grid message) as the labels::BevGrid every module computes with.
#pragma once

#include "stages/labels/bev_grid.h"
#include "stages/model/model_options.pb.h"

namespace tbp::stages {

inline labels::BevGrid BevGridFrom(const BevGridOptions& o) {
  labels::BevGrid grid;
  grid.x = {o.x_min(), o.x_max(), o.resolution()};
  grid.y = {o.y_min(), o.y_max(), o.resolution()};
  return grid;
}

}  // namespace tbp::stages
