#include "data/synthetic/polyline.h"

#include <algorithm>
#include <cmath>

namespace tbp::synthetic {

void Polyline::Append(const Vec2& p) {
  if (!pts_.empty()) {
    const double d = (p - pts_.back()).norm();
    if (d < 1e-6) return;
    cum_.push_back(cum_.back() + d);
  } else {
    cum_.push_back(0.0);
  }
  pts_.push_back(p);
}

Polyline::Sample Polyline::At(double s) const {
  if (pts_.size() == 1) return {pts_[0], 0.0};
  s = std::clamp(s, 0.0, Length());
  // The segment [i, i+1] holding s.
  size_t i = std::upper_bound(cum_.begin(), cum_.end(), s) - cum_.begin();
  i = std::clamp<size_t>(i, 1, pts_.size() - 1) - 1;
  const Vec2 d = pts_[i + 1] - pts_[i];
  const double len = cum_[i + 1] - cum_[i];
  const double f = len > 0 ? (s - cum_[i]) / len : 0.0;
  return {pts_[i] + f * d, std::atan2(d.y(), d.x())};
}

}  // namespace tbp::synthetic
