// The synthetic nuScenes-format world generator: the library behind `tbp generate`.
//
// Contract: GenerateDataset(options) writes a complete nuScenes root under options.out_dir:
//   <version>/{13 tables}.json and <version>/splits.json ({"train": [...], "val": [...]}),
//   samples/CAM_*/*.jpg (6 cameras), samples/LIDAR_TOP/*.pcd.bin, with `sweeps` also
//   sweeps/CAM_*/*.jpg and sweeps/LIDAR_TOP/*.pcd.bin (the non-key frames, scene_writer.h),
//   maps/<md5>.png (semantic prior) and maps/expansion/<location>.json per location used,
//   synthetic_manifest.json (outside the version folder: per-sample annotation counts and the
//   options, so tests can check a reader against ground truth).
// Scenes alternate between boston-seaport and singapore-onenorth; each scene has its own log.
// Output is a pure function of the options: same options => byte-identical files (files of
// an earlier, larger run in the same folder are not removed). Sweeps only add: with them the
// key frames, annotations, maps and splits are those of the same options without them, and
// only the key frames' prev/next change (they lead through the sweeps). `on_scene` is called
// after each scene. ValidateOptions() names the offending option.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/status.h"

namespace tbp::synthetic {

// The generator's output version, written into synthetic_manifest.json as "generator_version".
// Bump it in any change that makes the same options give different files: the pinned outputs of
// the shipped models (tests/pinned) are pinned on a world of one version and ask to be re-pinned
// when it changes.
inline constexpr int kGeneratorVersion = 1;

struct GeneratorOptions {
  std::string out_dir;
  std::string version = "v1.0-mini";
  int num_scenes = 10;
  int samples_per_scene = 40;  // 20 s at 2 Hz, like a nuScenes scene
  int image_width = 1600;
  int image_height = 900;
  uint64_t seed = 0;
  int jpeg_quality = 90;
  bool sweeps = false;  // cameras at 12 Hz and LIDAR_TOP at 20 Hz between the key frames
  // Each camera's key frame taken when the lidar passes it, 0 to 42 ms after the sample's
  // (sweeps.h, CameraDelayUs), with its own ego pose, as in nuScenes. Changes the key frames'
  // images, camera timestamps and camera poses, and so visibility.
  bool camera_delays = false;
};

struct SceneReport {
  int index = 0, total = 0;
  std::string name, location;
  int samples = 0, annotations = 0, instances = 0;
  int sweeps = 0;  // non-key-frame sample_data, all channels
  double seconds = 0;
};

struct GenerateSummary {
  int scenes = 0, samples = 0, annotations = 0, instances = 0;
  int images = 0;  // camera images, key frames and sweeps
  int sweeps = 0;  // non-key-frame sample_data, all channels
  double seconds = 0;
};

Status ValidateOptions(const GeneratorOptions& options);

StatusOr<GenerateSummary> GenerateDataset(const GeneratorOptions& options,
                                          const std::function<void(const SceneReport&)>& on_scene = nullptr);

// "WxH" -> width, height (both >= 16); the error names `option`.
Status ParseImageSize(const std::string& text, const std::string& option, int* width, int* height);

}  // namespace tbp::synthetic
