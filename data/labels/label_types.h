// What label generation needs from a dataset, independent of how it was read: per frame
// of a window, the LIDAR_TOP ego pose and the annotated boxes (global frame); and the dense
// arrays it returns. Torch-free: data/labels/label_tensors.h turns the arrays into tensors.
#pragma once

#include <Eigen/Geometry>

#include <cstdint>
#include <string>
#include <vector>

namespace tbp::labels {

struct LabelBox {
  std::string instance_token;
  std::string category;                              // nuScenes category name, e.g. "vehicle.car"
  int visibility = 4;                                // nuScenes visibility level 1..4 (1 = 0-40 % visible)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // global frame, metres
  Eigen::Vector3d wlh = Eigen::Vector3d::Ones();     // width (y), length (x), height
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};

struct LabelFrame {
  // LIDAR_TOP ego -> global (full rotation); the BEV frame is its yaw-only version.
  Eigen::Matrix4d ego_pose = Eigen::Matrix4d::Identity();
  std::vector<LabelBox> boxes;  // in the dataset's annotation order
};

// A dense C-order array with its shape.
template <typename T>
struct LabelArray {
  std::vector<int64_t> shape;
  std::vector<T> values;
};

}  // namespace tbp::labels
