#include "data/nuscenes/windows.h"

namespace tbp::nuscenes {
namespace {

// Why `sample` has no full window, or "" when it has one.
std::string MissingReason(const Database& db, Row sample, const WindowSpec& spec) {
  const Row scene = db.SceneOf(sample);
  const auto& order = db.SceneSamples(scene);
  const int n = static_cast<int>(order.size());
  const int pos = db.PositionInScene(sample);
  const int length = spec.past + spec.future;
  const std::string where = StrCat() << db.scene(scene).name << " (key frame " << pos << " of " << n << ")";
  if (n < length) {
    return StrCat() << "scene shorter than the window: " << db.scene(scene).name << " has " << n
                    << " key frames, the window needs " << length;
  }
  if (pos + 1 < spec.past) {
    return StrCat() << "too close to the scene start: " << where << " has " << pos
                    << " earlier key frames, the window needs " << spec.past - 1;
  }
  if (n - 1 - pos < spec.future) {
    return StrCat() << "too close to the scene end: " << where << " has " << n - 1 - pos
                    << " later key frames, the window needs " << spec.future;
  }
  return "";
}

}  // namespace

StatusOr<Window> WindowOf(const Database& db, Row sample, const WindowSpec& spec) {
  if (sample >= db.sample_count()) {
    return InvalidArgumentError(StrCat() << "sample row " << sample << " out of range");
  }
  if (spec.past < 1 || spec.future < 0) {
    return InvalidArgumentError(StrCat() << "window needs past >= 1 and future >= 0, got " << spec.past << " and "
                                         << spec.future);
  }
  const std::string reason = MissingReason(db, sample, spec);
  if (!reason.empty()) {
    return FailedPreconditionError(StrCat() << "sample " << db.Str(db.sample(sample).token) << ": " << reason);
  }
  const auto& order = db.SceneSamples(db.SceneOf(sample));
  const int pos = db.PositionInScene(sample);
  Window w;
  w.past.assign(order.begin() + (pos + 1 - spec.past), order.begin() + pos + 1);
  w.future.assign(order.begin() + pos + 1, order.begin() + pos + 1 + spec.future);
  return w;
}

WindowedSamples SamplesWithFullWindow(const Database& db, const std::vector<Row>& scenes, const WindowSpec& spec) {
  WindowedSamples out;
  for (Row scene : scenes) {
    for (Row s : db.SceneSamples(scene)) {
      std::string reason = MissingReason(db, s, spec);
      if (reason.empty()) {
        out.samples.push_back(s);
      } else {
        out.skipped.push_back({std::string(db.Str(db.sample(s).token)), std::move(reason)});
      }
    }
  }
  return out;
}

}  // namespace tbp::nuscenes
