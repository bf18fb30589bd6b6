// Sensor channel names and the camera order every consumer of the reader sees.
//
// Contract: kCameraChannels is the project's camera order: CAM_FRONT,
// CAM_FRONT_RIGHT, CAM_BACK_RIGHT, CAM_BACK, CAM_BACK_LEFT, CAM_FRONT_LEFT, i.e. clockwise
// from the front. It differs from FIERY's IMAGE.NAMES order; index i here is camera i in
// every tensor the pipeline builds. LIDAR_TOP's ego pose defines the BEV frame.
#pragma once

#include <array>
#include <string_view>

namespace tbp::nuscenes {

inline constexpr int kNumCameras = 6;
inline constexpr std::array<std::string_view, kNumCameras> kCameraChannels = {
    "CAM_FRONT", "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK", "CAM_BACK_LEFT", "CAM_FRONT_LEFT"};
inline constexpr std::string_view kLidarChannel = "LIDAR_TOP";

// The position of `channel` in kCameraChannels, or -1.
inline int CameraIndex(std::string_view channel) {
  for (int i = 0; i < kNumCameras; ++i) {
    if (kCameraChannels[i] == channel) return i;
  }
  return -1;
}

}  // namespace tbp::nuscenes
