// SceneWriter: simulates one scene and writes its records and sensor files.
//
// Contract: WriteScene() spawns and simulates the scene's agents, and for each of its
// keyframes (2 Hz, timestamps in microseconds) renders the six cameras to
// samples/<CAM>/<logfile>__<CAM>__<ts>.jpg, scans LIDAR_TOP to
// samples/LIDAR_TOP/<logfile>__LIDAR_TOP__<ts>.pcd.bin, and adds to `tables`: the scene's log,
// its 7 calibrated_sensor rows, sample, sample_data and ego_pose (one per sample_data, z = 0,
// yaw-only) rows with prev/next chains, and the instance / sample_annotation rows of every
// non-ego agent whose centre lies within kAnnotationRange of the ego in both ego x and y (the
// BEV grid's square, with a margin), with visibility from the rendered id buffers,
// num_lidar_pts from the scan and attributes from the motion state. With `sweeps` it also
// writes each sensor's non-key frames between consecutive keyframes (sweeps.h) to
// sweeps/<CHANNEL>/, rendered and scanned at their own instants from the same simulation, each
// with its own ego_pose; a sweep belongs to the sample that follows it, and the prev/next
// chain of a channel runs through its sweeps. Key frames do not depend on `sweeps`: the same
// tokens, files and rows, but for their prev/next. With `camera_delays` camera c's key frame is
// taken CameraDelayUs(its yaw) after the sample's timestamp (the lidar's), rendered at that instant
// with an ego_pose of its own. Tokens depend only on (seed, scene index,
// record position), a sweep's on its channel and timestamp. Errors name the file that failed.
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/status.h"
#include "data/synthetic/camera_rig.h"
#include "data/synthetic/location.h"
#include "data/synthetic/tables.h"

namespace tbp::synthetic {

constexpr double kAnnotationRange = 55.0;        // metres, |x| and |y| in the ego frame
constexpr int64_t kKeyframeIntervalUs = 500000;  // 2 Hz

struct SceneSpec {
  int index = 0;
  std::string name;
  const Location* location = nullptr;
  int num_samples = 10;
  int64_t start_timestamp_us = 0;
  uint64_t seed = 0;  // the dataset seed; the scene derives its own streams from it
  int jpeg_quality = 90;
  bool sweeps = false;         // also write the non-key frames between keyframes
  bool camera_delays = false;  // cameras take their key frames CameraDelayUs after the lidar
};

struct SceneResult {
  std::string scene_token;
  std::string log_token;
  int samples = 0, annotations = 0, instances = 0;
  int sweeps = 0;                   // non-key-frame sample_data rows, all channels
  int sweep_images = 0;             // the camera ones among them
  nlohmann::ordered_json manifest;  // per-sample ground truth for the expected-output manifest
};

StatusOr<SceneResult> WriteScene(const SceneSpec& spec, const std::vector<CameraModel>& rig,
                                 const std::string& dataroot, const TokenFactory& tokens, NuScenesTables& tables);

}  // namespace tbp::synthetic
