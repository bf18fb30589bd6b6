// Polyline: a 2-D path parameterised by arc length, what every moving agent follows.
//
// Contract: points are appended in order (consecutive duplicates are dropped); At(s) clamps s
// to [0, Length()] and returns the interpolated position and the heading of the segment there,
// so an agent's yaw is always the direction it moves in.
#pragma once

#include <vector>

#include "data/synthetic/geometry.h"

namespace tbp::synthetic {

class Polyline {
 public:
  void Append(const Vec2& p);
  double Length() const { return cum_.empty() ? 0.0 : cum_.back(); }
  bool empty() const { return pts_.empty(); }
  const std::vector<Vec2>& points() const { return pts_; }

  struct Sample {
    Vec2 xy;
    double yaw;
  };
  Sample At(double s) const;

 private:
  std::vector<Vec2> pts_;
  std::vector<double> cum_;  // arc length at each point
};

}  // namespace tbp::synthetic
