// The paper graph's model parts at full size, built and seeded as the graph's nodes build them:
// each part's multiply-accumulates counted on its reference path (bench/paper/mac_counter.h,
// plus the deformable samples, which no ATen operator does), and each fused inference path
// against the part's own module forward on the same seeded inputs.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/graph_config.h"
#include "core/status.h"
#include "proto/graph.pb.h"

namespace tbp::bench {

struct PartCheck {
  std::string node;         // the graph node whose one call this is
  std::string call;         // what one call is: "one camera image", "one frame", "one sample"
  double gmac = 0;          // per call
  double reference_s = 0;   // the module's forward, seconds
  double fused_s = 0;       // the inference path (0: the part has none)
  double max_abs_diff = 0;  // fused against reference
  double max_abs = 0;       // largest reference output, for scale
};

// config: the resolved paper graph (plugins loaded). Runs on the caller's intra-op threads.
StatusOr<std::vector<PartCheck>> CheckParts(const GraphConfig& config);

// The decode node's image size (height, width), and the backbone's feature map sizes for it:
// stride 8 first, then halving (rounded up), `levels` of them.
StatusOr<std::pair<int64_t, int64_t>> DecodeImageSize(const GraphConfig& config);
std::vector<std::pair<int64_t, int64_t>> BackboneLevelSizes(int64_t height, int64_t width, int64_t levels);

// The graph's backbone on `images` random images of the decode node's size: the median seconds
// of `runs` forwards (after one warm-up), in inference mode.
StatusOr<double> BackboneSeconds(const GraphConfig& config, int images, int runs);

}  // namespace tbp::bench
