// BevGridOptions (the configs' grid message) as the BevGrid every module computes with.
#pragma once

#include "geometry/bev_grid.h"
#include "proto/model_options.pb.h"

namespace tbp::geometry {

inline BevGrid BevGridFrom(const BevGridOptions& o) {
  BevGrid grid;
  grid.x = {o.x_min(), o.x_max(), o.resolution()};
  grid.y = {o.y_min(), o.y_max(), o.resolution()};
  return grid;
}

}  // namespace tbp::geometry
