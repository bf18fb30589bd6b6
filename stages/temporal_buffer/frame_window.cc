#include "stages/temporal_buffer/frame_window.h"

#include <algorithm>

namespace tbp::stages {

bool FollowsDirectly(const FrameKey& previous, const FrameKey& next) {
  return previous.scene_token == next.scene_token && next.index_in_scene == previous.index_in_scene + 1;
}

std::vector<SlotSource> WindowLayout(int size, int held) {
  held = std::clamp(held, 1, std::max(size, 1));
  // The `missing` oldest slots repeat held frame 0; slot s >= missing holds frame s - missing.
  const int missing = size - held;
  std::vector<SlotSource> layout(size);
  for (int s = 0; s < size; ++s) {
    layout[s].held_index = std::max(0, s - missing);
    layout[s].valid = s >= missing;
  }
  return layout;
}

}  // namespace tbp::stages
