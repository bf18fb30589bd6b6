#include "data/synthetic/visibility.h"

#include <algorithm>

namespace tbp::synthetic {

std::string TokenForFraction(double fraction) {
  if (fraction < 0.4) return "1";
  if (fraction < 0.6) return "2";
  if (fraction < 0.8) return "3";
  return "4";
}

void VisibilityAccumulator::AddCamera(const RenderOutput& render) {
  std::unordered_map<int, int> visible;
  for (int v = 0; v < render.ids.rows; ++v) {
    const int* row = render.ids.ptr<int>(v);
    for (int u = 0; u < render.ids.cols; ++u) {
      if (row[u] >= 0) ++visible[row[u]];
    }
  }
  for (const auto& [id, total] : render.silhouette_pixels) {
    const auto it = visible.find(id);
    const double f = it == visible.end() ? 0.0 : std::min(1.0, double(it->second) / total);
    double& best = best_[id];
    best = std::max(best, f);
  }
}

double VisibilityAccumulator::Fraction(int id) const {
  const auto it = best_.find(id);
  return it == best_.end() ? 0.0 : it->second;
}

}  // namespace tbp::synthetic
