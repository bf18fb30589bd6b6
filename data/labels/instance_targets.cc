#include "data/labels/instance_targets.h"

#include <cmath>

namespace tbp::labels {

Centres InstanceCentres(const cv::Mat& instance) {
  CV_Assert(instance.type() == CV_32S);
  std::map<int, std::array<double, 3>> sums;  // id -> row sum, col sum, count
  for (int r = 0; r < instance.rows; ++r) {
    const int32_t* p = instance.ptr<int32_t>(r);
    for (int c = 0; c < instance.cols; ++c) {
      const int id = p[c];
      if (id == 0) continue;
      auto& s = sums[id];
      s[0] += r;
      s[1] += c;
      s[2] += 1;
    }
  }
  Centres centres;
  for (const auto& [id, s] : sums) {
    centres[id] = {std::nearbyint(s[0] / s[2]), std::nearbyint(s[1] / s[2])};
  }
  return centres;
}

cv::Mat CentreHeatmap(const cv::Mat& instance, const Centres& centres, double sigma) {
  cv::Mat heat = cv::Mat::zeros(instance.rows, instance.cols, CV_32F);
  const double s2 = sigma * sigma;
  for (const auto& [id, c] : centres) {
    for (int r = 0; r < heat.rows; ++r) {
      float* h = heat.ptr<float>(r);
      for (int k = 0; k < heat.cols; ++k) {
        const double d2 = (r - c.first) * (r - c.first) + (k - c.second) * (k - c.second);
        h[k] = std::max(h[k], static_cast<float>(std::exp(-d2 / s2)));
      }
    }
  }
  return heat;
}

VectorPlanes IgnoredVector(int rows, int cols) {
  return {cv::Mat(rows, cols, CV_32F, cv::Scalar(kIgnore)), cv::Mat(rows, cols, CV_32F, cv::Scalar(kIgnore))};
}

VectorPlanes OffsetTarget(const cv::Mat& instance, const Centres& centres) {
  CV_Assert(instance.type() == CV_32S);
  VectorPlanes offset = IgnoredVector(instance.rows, instance.cols);
  for (int r = 0; r < instance.rows; ++r) {
    const int32_t* p = instance.ptr<int32_t>(r);
    for (int c = 0; c < instance.cols; ++c) {
      const int id = p[c];
      if (id == 0) continue;
      const auto& centre = centres.at(id);
      offset[0].at<float>(r, c) = static_cast<float>(centre.first - r);
      offset[1].at<float>(r, c) = static_cast<float>(centre.second - c);
    }
  }
  return offset;
}

VectorPlanes FlowTarget(const cv::Mat& instance_t, const Centres& centres_t, const cv::Mat& instance_next_in_t) {
  CV_Assert(instance_t.type() == CV_32S);
  const Centres next = InstanceCentres(instance_next_in_t);
  VectorPlanes flow = IgnoredVector(instance_t.rows, instance_t.cols);
  for (int r = 0; r < instance_t.rows; ++r) {
    const int32_t* p = instance_t.ptr<int32_t>(r);
    for (int c = 0; c < instance_t.cols; ++c) {
      const int id = p[c];
      if (id == 0) continue;
      auto it = next.find(id);
      if (it == next.end()) continue;  // gone at t+1 or warped off the grid
      const auto& now = centres_t.at(id);
      flow[0].at<float>(r, c) = static_cast<float>(it->second.first - now.first);
      flow[1].at<float>(r, c) = static_cast<float>(it->second.second - now.second);
    }
  }
  return flow;
}

}  // namespace tbp::labels
