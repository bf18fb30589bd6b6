// Sweeps: when each sensor captures between two key frames.
//
// Contract: cameras run at about 12 Hz and LIDAR_TOP at 20 Hz while key frames come at 2 Hz,
// so between two key frames a camera has kCameraSweeps sweeps and the lidar kLidarSweeps.
// SweepTimestamps() returns the `count` instants strictly between the key frames at `key_us`
// and `key_us + interval_us`, increasing: the even cadence interval_us / (count + 1), each
// moved by a draw in [-jitter_us, jitter_us] from `rng` (the generator gives the spinning
// lidar none and the cameras a millisecond or two, so their instants differ). With jitter_us
// below half the cadence they stay increasing and inside the interval. The caller derives
// `rng` from the scene, the channel and the interval, so the sweeps disturb no stream of the
// key frames.
#pragma once

#include <cstdint>
#include <vector>

#include "data/synthetic/rng.h"

namespace tbp::synthetic {

inline constexpr int kCameraSweeps = 5;           // 12 Hz: 6 frames per 0.5 s, one a key frame
inline constexpr int kLidarSweeps = 9;            // 20 Hz: 10 per 0.5 s
inline constexpr int64_t kCameraJitterUs = 2000;  // far below the 83 ms between camera frames

std::vector<int64_t> SweepTimestamps(int64_t key_us, int64_t interval_us, int count, int64_t jitter_us, Rng& rng);

// nuScenes' cameras fire when the spinning lidar (20 Hz, one turn in 50 ms) sweeps across
// their field of view, so the six images of one sample are up to about 42 ms apart. The lidar
// turns clockwise seen from above, starting at the front: a camera whose optical axis has
// `yaw` in the ego frame (counter-clockwise positive, 0 ahead) fires ((-yaw) mod 2 pi) / 2 pi
// of a turn after the lidar's key frame (CAM_FRONT 0 ms, CAM_FRONT_RIGHT about 8, CAM_FRONT_LEFT
// about 42).
inline constexpr int64_t kLidarSpinUs = 50000;
int64_t CameraDelayUs(double yaw);

}  // namespace tbp::synthetic
