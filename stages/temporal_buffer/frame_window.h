// FrameWindow: the last T+1 frames of the current scene, as the temporal buffer emits them.
// Pure logic, no graph and no tensors (the node decides what a frame holds).
//
// Contract:
//  - Push(key, frame) appends the frame and returns the window: exactly `size` (= T+1)
//    slots, oldest first, the pushed (present) frame last; slot s has offset s - T.
//  - The first frames of a scene: while fewer than T+1 real frames are held, the missing
//    older slots repeat the OLDEST real frame of the scene, with `valid` false. Frame 0
//    of a scene therefore gives [f0, f0, f0] (valid 0, 0, 1) for T+1 = 3, frame 1 gives
//    [f0, f0, f1] (0, 1, 1). Repeating a real frame (not zeros) keeps every slot a
//    plausible input; `valid` lets a consumer mask or count the repeats.
//  - Adjacency: a frame extends the window only if it has the same scene_token as the
//    previous push and index_in_scene exactly one more. Otherwise (a new scene, a skipped
//    or failed sample, a repeat or a step back) the window is cleared first, so frames
//    from before a gap never pose as adjacent to those after it.
//  - Clear() empties the window (the node calls it from Reset()).
#pragma once

#include <cstdint>
#include <deque>
#include <string>
#include <utility>
#include <vector>

namespace tbp::stages {

// Where a frame sits in its scene.
struct FrameKey {
  std::string scene_token;
  int64_t index_in_scene = 0;
};

// True when `next` directly follows `previous` in one scene.
bool FollowsDirectly(const FrameKey& previous, const FrameKey& next);

// Which held frame fills each slot of a window of `size` slots when `held` real frames
// (1 <= held <= size, oldest first) are available: the rule above as index arithmetic.
struct SlotSource {
  int held_index = 0;  // index into the held frames, 0 = oldest
  bool valid = false;  // false for a repeat of the oldest frame
};
std::vector<SlotSource> WindowLayout(int size, int held);

template <typename Frame>
struct WindowSlot {
  FrameKey key;  // of the frame in the slot (the oldest real one for a repeat)
  Frame frame;
  bool valid = false;  // false when the slot repeats the oldest real frame
  int offset = 0;      // slot's nominal time relative to the present: -T .. 0
};

template <typename Frame>
class FrameWindow {
 public:
  // `size` = T+1 >= 1 slots per window.
  explicit FrameWindow(int size) : size_(size < 1 ? 1 : size) {}

  int size() const { return size_; }
  // Real frames currently held (0 .. size).
  int held() const { return static_cast<int>(frames_.size()); }

  void Clear() { frames_.clear(); }

  std::vector<WindowSlot<Frame>> Push(FrameKey key, Frame frame) {
    if (!frames_.empty() && !FollowsDirectly(frames_.back().first, key)) frames_.clear();
    frames_.emplace_back(std::move(key), std::move(frame));
    if (static_cast<int>(frames_.size()) > size_) frames_.pop_front();
    std::vector<WindowSlot<Frame>> window;
    window.reserve(size_);
    const std::vector<SlotSource> layout = WindowLayout(size_, held());
    for (int s = 0; s < size_; ++s) {
      const auto& [k, f] = frames_[layout[s].held_index];
      window.push_back({k, f, layout[s].valid, s - (size_ - 1)});
    }
    return window;
  }

 private:
  int size_;
  std::deque<std::pair<FrameKey, Frame>> frames_;  // oldest first, at most size_
};

}  // namespace tbp::stages
