#include "data/synthetic/ground_shader.h"

#include <algorithm>
#include <cmath>

#include "data/synthetic/rng.h"

namespace tbp::synthetic {
namespace {

// A value in [-1, 1] per 25 cm cell: the grain of asphalt, grass and concrete.
double CellNoise(double x, double y) {
  const int64_t cx = static_cast<int64_t>(std::floor(x * 4.0));
  const int64_t cy = static_cast<int64_t>(std::floor(y * 4.0));
  const uint64_t h = Mix64(static_cast<uint64_t>(cx) * 0x9e3779b97f4a7c15ULL ^ static_cast<uint64_t>(cy));
  return static_cast<double>(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

}  // namespace

cv::Vec3b GroundShader::GroundColor(double x, double y, double dist) const {
  const GroundClass g = net_ ? net_->GroundAt(x, y) : GroundClass::kRoad;
  cv::Vec3f c;
  double grain = 6;
  switch (g) {
    case GroundClass::kRoad: c = {78, 77, 75}; break;
    case GroundClass::kParking: c = {92, 92, 90}; break;
    case GroundClass::kWhiteLine:
      c = {225, 228, 228};
      grain = 3;
      break;
    case GroundClass::kYellowLine:
      c = {40, 185, 225};
      grain = 3;
      break;
    case GroundClass::kCurb: c = {125, 128, 130}; break;
    case GroundClass::kSidewalk: {
      c = {160, 166, 170};
      // Tile joints every 1.5 m.
      const double fx = x / 1.5 - std::floor(x / 1.5), fy = y / 1.5 - std::floor(y / 1.5);
      if (fx < 0.03 || fy < 0.03) c = {120, 124, 128};
      break;
    }
    case GroundClass::kGrass:
      c = {55, 120, 75};
      grain = 14;
      break;
  }
  const double amp = grain * std::exp(-dist / 40.0);
  const float n = static_cast<float>(amp * CellNoise(x, y));
  c += cv::Vec3f(n, n, n);
  const float haze = static_cast<float>(1.0 - std::exp(-dist / 350.0));
  c = c * (1.f - haze) + Haze() * haze;
  return cv::Vec3b(cv::saturate_cast<uint8_t>(c[0]), cv::saturate_cast<uint8_t>(c[1]),
                   cv::saturate_cast<uint8_t>(c[2]));
}

cv::Vec3b GroundShader::SkyColor(double elevation) {
  const float t = static_cast<float>(std::clamp(elevation / 0.5, 0.0, 1.0));
  const cv::Vec3f zenith(215.f, 160.f, 105.f);
  const cv::Vec3f c = Haze() * (1.f - t) + zenith * t;
  return cv::Vec3b(cv::saturate_cast<uint8_t>(c[0]), cv::saturate_cast<uint8_t>(c[1]),
                   cv::saturate_cast<uint8_t>(c[2]));
}

}  // namespace tbp::synthetic
