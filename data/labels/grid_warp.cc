#include "data/labels/grid_warp.h"

#include <cmath>

namespace tbp::labels {
namespace {

template <typename T>
cv::Mat Gather(const cv::Mat& plane, const std::vector<int32_t>& source, double outside) {
  cv::Mat out(plane.rows, plane.cols, plane.type(), cv::Scalar(outside));
  const T* in = plane.ptr<T>();
  T* o = out.ptr<T>();
  for (size_t i = 0; i < source.size(); ++i) {
    if (source[i] >= 0) o[i] = in[source[i]];
  }
  return out;
}

}  // namespace

WarpTheta BevWarpTheta(const Pose6& m, const geometry::BevGrid& grid, WarpMode mode) {
  const double c = std::cos(m[5]), s = std::sin(m[5]);
  const double ex = grid.x.half_extent(), ey = grid.y.half_extent();
  double tu, tv;  // translation in normalised (column, row) units
  if (mode == WarpMode::kFieryExact) {
    tu = m[1] / ey;
    tv = -m[0] / ex;
  } else {
    // Input point R^T (p - t): rows X, columns Y; column = +Y, row = +X.
    const double tx = c * m[0] + s * m[1];
    const double ty = -s * m[0] + c * m[1];
    tu = -ty / ey;
    tv = -tx / ex;
  }
  auto f = [](double v) { return static_cast<double>(static_cast<float>(v)); };
  return {{{f(c), f(-s), f(tu)}, {f(s), f(c), f(tv)}}};
}

NearestWarp::NearestWarp(const Pose6& motion, const geometry::BevGrid& grid, WarpMode mode)
    : rows_(grid.rows()), cols_(grid.cols()), source_(static_cast<size_t>(grid.rows()) * grid.cols(), -1) {
  const WarpTheta t = BevWarpTheta(motion, grid, mode);
  const double w = cols_, h = rows_;
  for (int r = 0; r < rows_; ++r) {
    const double v = (2.0 * r + 1.0) / h - 1.0;  // cell centres, align_corners = false
    for (int c = 0; c < cols_; ++c) {
      const double u = (2.0 * c + 1.0) / w - 1.0;
      const double in_u = t[0][0] * u + t[0][1] * v + t[0][2];
      const double in_v = t[1][0] * u + t[1][1] * v + t[1][2];
      // Back to cells, then nearest with ties to even (grid_sample rounds with nearbyint).
      const double col = std::nearbyint(((in_u + 1.0) * w - 1.0) / 2.0);
      const double row = std::nearbyint(((in_v + 1.0) * h - 1.0) / 2.0);
      if (col >= 0 && col < w && row >= 0 && row < h) {
        source_[static_cast<size_t>(r) * cols_ + c] = static_cast<int32_t>(row) * cols_ + static_cast<int32_t>(col);
      }
    }
  }
}

cv::Mat NearestWarp::Apply(const cv::Mat& plane, double outside) const {
  CV_Assert(plane.rows == rows_ && plane.cols == cols_ && plane.isContinuous());
  switch (plane.type()) {
    case CV_32S: return Gather<int32_t>(plane, source_, outside);
    case CV_32F: return Gather<float>(plane, source_, outside);
    case CV_8U: return Gather<uint8_t>(plane, source_, outside);
    default: CV_Error(cv::Error::StsUnsupportedFormat, "NearestWarp: planes are CV_32S, CV_32F or CV_8U");
  }
}

}  // namespace tbp::labels
