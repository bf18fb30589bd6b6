#include "data/labels/box_raster.h"

#include <opencv2/imgproc.hpp>

#include "data/labels/ego_motion.h"
#include "geometry/rigid.h"

namespace tbp::labels {

bool CountsAsVehicle(const LabelBox& box, bool filter_invisible) {
  if (box.category.find("vehicle") == std::string::npos) return false;
  return !(filter_invisible && box.visibility == 1);
}

cv::Mat RasterizeInstances(const LabelFrame& frame, const geometry::BevGrid& grid, bool filter_invisible,
                           InstanceIds* ids) {
  cv::Mat instance = cv::Mat::zeros(grid.rows(), grid.cols(), CV_32S);
  const Eigen::Matrix4d global_to_bev = geometry::YawOnly(frame.ego_pose).inverse();
  for (const LabelBox& box : frame.boxes) {
    if (!CountsAsVehicle(box, filter_invisible)) continue;
    auto [it, added] = ids->emplace(box.instance_token, static_cast<int>(ids->size()) + 1);
    const double half_w = box.wlh.x() / 2, half_l = box.wlh.y() / 2, half_h = box.wlh.z() / 2;
    const Eigen::Matrix3d r = box.rotation.normalized().toRotationMatrix();
    // Bottom corners, cyclic: front-left, front-right, back-right, back-left.
    const double corners[4][2] = {{half_l, half_w}, {half_l, -half_w}, {-half_l, -half_w}, {-half_l, half_w}};
    std::vector<cv::Point> polygon;
    for (const auto& c : corners) {
      const Eigen::Vector3d global = box.center + r * Eigen::Vector3d(c[0], c[1], -half_h);
      const Eigen::Vector4d ego = global_to_bev * global.homogeneous();
      polygon.emplace_back(static_cast<int>(grid.y.Lattice(ego.y())),   // column
                           static_cast<int>(grid.x.Lattice(ego.x())));  // row
    }
    cv::fillPoly(instance, std::vector<std::vector<cv::Point>>{polygon}, cv::Scalar(it->second));
  }
  return instance;
}

}  // namespace tbp::labels
