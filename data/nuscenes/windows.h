// Temporal windows of key-frame samples (docs/engine.md).
//
// Contract: a sample's window is `past` key frames ending with the sample itself (oldest
// first; T+1 = 3) and the `future` key frames after it (T' = 4), all within its scene:
// windows never cross a scene boundary (FIERY's rule). WindowOf fails with
// FailedPrecondition naming the sample, its scene and what is missing;
// SamplesWithFullWindow keeps, in scene order, the samples of the given scenes whose full
// window exists and says for every other sample why it was skipped.
#pragma once

#include <string>
#include <vector>

#include "core/status.h"
#include "data/nuscenes/database.h"

namespace tbp::nuscenes {

struct WindowSpec {
  int past = 3;    // T + 1, including the present sample
  int future = 4;  // T'
};

struct Window {
  std::vector<Row> past;    // oldest first; past.back() is the present sample
  std::vector<Row> future;  // nearest first
  Row present() const { return past.back(); }
};

StatusOr<Window> WindowOf(const Database& db, Row sample, const WindowSpec& spec = {});

struct SkippedSample {
  std::string token;
  std::string reason;  // e.g. "scene-0061 has 5 key frames, shorter than the window of 7"
};

struct WindowedSamples {
  std::vector<Row> samples;
  std::vector<SkippedSample> skipped;
};

WindowedSamples SamplesWithFullWindow(const Database& db, const std::vector<Row>& scenes, const WindowSpec& spec = {});

}  // namespace tbp::nuscenes
