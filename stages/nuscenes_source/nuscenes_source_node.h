// NuScenesSourceNode: a nuScenes split as a stream of samples, in scene order.
//
//   Outputs  SAMPLE  tbp.SampleRef  one packet per sample: its six cameras (image path,
//                    intrinsics, camera -> ego, ego -> global at the image time, image
//                    size), the LIDAR_TOP ego pose that defines the BEV frame, and the
//                    tokens of its window (past frames oldest first ending with it, then
//                    the future frames). Packet meta carries sample token, scene token and
//                    the index in the scene, so ordered nodes reset at scene changes.
//   Options  NuScenesSourceOptions (dataroot, version, split; empty = the run's
//            --dataroot/--version/--split; window sizes; require_full_window; max_samples)
//   Shards   with the run parameter shard=I/N it emits only shard I's scenes (whole scenes,
//            balanced by sample count: data/nuscenes/shards.h, after max_samples) and
//            writes shard_plan.json into the run folder (core/shard_outputs.h).
//   Resume   with resume=1 (tbp run/eval --resume, core/run_journal.h) it skips the scenes
//            whose samples are all in resume_done, after the shard's cut.
//   Concurrency: source (serial). Open loads the tables once (tbp check gives a full report
//   on a broken root); images are not read here.
// Example:
//   node { name: "dataset" node: "NuScenesSourceNode" output_stream: "SAMPLE:sample"
//          options { [type.googleapis.com/tbp.NuScenesSourceOptions] { split: "mini_val" } } }
#pragma once

#include <memory>
#include <vector>

#include "core/node.h"
#include "data/nuscenes/database.h"
#include "data/nuscenes/windows.h"
#include "stages/nuscenes_source/nuscenes_source_options.pb.h"

namespace tbp::stages {

inline constexpr const char* kSampleRefType = "tbp.SampleRef";

class NuScenesSourceNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kSample = "SAMPLE";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;
  int64_t SizeHint() const override { return static_cast<int64_t>(samples_.size()); }
  std::vector<std::pair<std::string, std::string>> PendingSamples() const override;

 private:
  NuScenesSourceOptions options_;
  std::unique_ptr<nuscenes::Database> db_;
  std::vector<nuscenes::Row> samples_;
  size_t next_ = 0;
};

}  // namespace tbp::stages
