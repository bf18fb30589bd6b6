// Visibility: how much of each box the six cameras see, as a nuScenes visibility token.
//
// Contract: per camera, a box's fraction is (pixels where the id buffer shows the box) /
// (pixels its silhouette covers in that image if nothing occluded it); AddCamera() feeds one
// rendered camera, Fraction() is the maximum over the cameras fed so far (0 if no camera saw
// the box's silhouette at all). TokenForFraction() maps a fraction to the visibility table's
// tokens: "1" = [0, 0.4), "2" = [0.4, 0.6), "3" = [0.6, 0.8), "4" = [0.8, 1].
#pragma once

#include <string>
#include <unordered_map>

#include "data/synthetic/renderer.h"

namespace tbp::synthetic {

std::string TokenForFraction(double fraction);

class VisibilityAccumulator {
 public:
  void AddCamera(const RenderOutput& render);
  double Fraction(int id) const;
  std::string Token(int id) const { return TokenForFraction(Fraction(id)); }

 private:
  std::unordered_map<int, double> best_;
};

}  // namespace tbp::synthetic
