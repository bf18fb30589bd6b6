// FrameWindow: streaming windows equal windows rebuilt from scratch for every sample, the
// first-frames rule, and restarts at scene changes and gaps.
#include "stages/temporal_buffer/frame_window.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

namespace tbp::stages {
namespace {

struct StreamFrame {
  std::string scene;
  int64_t index;
};

// Two scenes of 5 and 4 frames.
std::vector<StreamFrame> TwoScenes() {
  std::vector<StreamFrame> s;
  for (int i = 0; i < 5; ++i) s.push_back({"A", i});
  for (int i = 0; i < 4; ++i) s.push_back({"B", i});
  return s;
}

// The window of sample k computed directly from the list: slots k-T..k, each clamped to the
// first frame of k's run of adjacent frames (valid only when not clamped).
struct Expected {
  int frame;
  bool valid;
};
std::vector<Expected> Recompute(const std::vector<StreamFrame>& stream, int k, int size) {
  int first = k;
  while (first > 0 && stream[first - 1].scene == stream[k].scene &&
         stream[first].index == stream[first - 1].index + 1) {
    --first;
  }
  std::vector<Expected> out;
  for (int j = k - (size - 1); j <= k; ++j) out.push_back({std::max(first, j), j >= first});
  return out;
}

void ExpectStreamMatchesRecomputation(const std::vector<StreamFrame>& stream, int size) {
  FrameWindow<int> window(size);
  for (int k = 0; k < static_cast<int>(stream.size()); ++k) {
    const auto got = window.Push({stream[k].scene, stream[k].index}, k);
    const auto want = Recompute(stream, k, size);
    ASSERT_EQ(got.size(), static_cast<size_t>(size)) << "sample " << k;
    for (int s = 0; s < size; ++s) {
      SCOPED_TRACE(::testing::Message() << "size " << size << " sample " << k << " slot " << s);
      EXPECT_EQ(got[s].frame, want[s].frame);
      EXPECT_EQ(got[s].valid, want[s].valid);
      EXPECT_EQ(got[s].offset, s - (size - 1));
      EXPECT_EQ(got[s].key.scene_token, stream[want[s].frame].scene);
      EXPECT_EQ(got[s].key.index_in_scene, stream[want[s].frame].index);
    }
  }
}

TEST(FrameWindowTest, StreamingEqualsRecomputationFromScratch) {
  for (int size : {1, 2, 3, 4, 6}) ExpectStreamMatchesRecomputation(TwoScenes(), size);
}

TEST(FrameWindowTest, FirstFramesRepeatTheOldestRealFrame) {
  FrameWindow<std::string> w(3);
  auto v0 = w.Push({"A", 0}, "f0");
  ASSERT_EQ(v0.size(), 3u);
  EXPECT_EQ(v0[0].frame, "f0");
  EXPECT_EQ(v0[1].frame, "f0");
  EXPECT_EQ(v0[2].frame, "f0");
  EXPECT_FALSE(v0[0].valid);
  EXPECT_FALSE(v0[1].valid);
  EXPECT_TRUE(v0[2].valid);
  auto v1 = w.Push({"A", 1}, "f1");
  EXPECT_EQ(v1[0].frame, "f0");
  EXPECT_EQ(v1[1].frame, "f0");
  EXPECT_EQ(v1[2].frame, "f1");
  EXPECT_FALSE(v1[0].valid);
  EXPECT_TRUE(v1[1].valid);
  EXPECT_TRUE(v1[2].valid);
  auto v3 = w.Push({"A", 2}, "f2");
  EXPECT_EQ(v3[0].frame, "f0");
  EXPECT_EQ(v3[2].frame, "f2");
  EXPECT_TRUE(v3[0].valid);
  auto v4 = w.Push({"A", 3}, "f3");
  EXPECT_EQ(v4[0].frame, "f1");
  EXPECT_EQ(v4[1].frame, "f2");
  EXPECT_EQ(v4[2].frame, "f3");
  EXPECT_EQ(w.held(), 3);
  EXPECT_EQ(v4[0].offset, -2);
  EXPECT_EQ(v4[2].offset, 0);
}

TEST(FrameWindowTest, WindowLayoutByHand) {
  auto l = WindowLayout(4, 2);  // held frames h0, h1 -> [h0, h0, h0, h1]
  ASSERT_EQ(l.size(), 4u);
  EXPECT_EQ(l[0].held_index, 0);
  EXPECT_EQ(l[1].held_index, 0);
  EXPECT_EQ(l[2].held_index, 0);
  EXPECT_EQ(l[3].held_index, 1);
  EXPECT_FALSE(l[0].valid);
  EXPECT_FALSE(l[1].valid);
  EXPECT_TRUE(l[2].valid);
  EXPECT_TRUE(l[3].valid);
  auto full = WindowLayout(3, 3);
  for (int s = 0; s < 3; ++s) {
    EXPECT_EQ(full[s].held_index, s);
    EXPECT_TRUE(full[s].valid);
  }
}

TEST(FrameWindowTest, NoFrameOfOneSceneInAWindowOfTheNext) {
  const auto stream = TwoScenes();
  FrameWindow<int> w(3);
  for (int k = 0; k < static_cast<int>(stream.size()); ++k) {
    for (const auto& slot : w.Push({stream[k].scene, stream[k].index}, k)) {
      EXPECT_EQ(stream[slot.frame].scene, stream[k].scene) << "sample " << k;
    }
  }
  // Adjacent indices across a scene change still restart (the scene token decides).
  FrameWindow<int> v(3);
  v.Push({"A", 0}, 0);
  v.Push({"A", 1}, 1);
  auto b = v.Push({"B", 2}, 2);
  for (const auto& slot : b) EXPECT_EQ(slot.frame, 2);
  EXPECT_EQ(v.held(), 1);
}

TEST(FrameWindowTest, GapRestartsTheWindow) {
  // Scene A with sample 2 missing (failed upstream), then a repeated index and a step back.
  const std::vector<StreamFrame> stream = {{"A", 0}, {"A", 1}, {"A", 3}, {"A", 4},
                                           {"A", 5}, {"A", 5}, {"A", 2}, {"A", 3}};
  ExpectStreamMatchesRecomputation(stream, 3);
  FrameWindow<int> w(3);
  w.Push({"A", 0}, 0);
  w.Push({"A", 1}, 1);
  auto after_gap = w.Push({"A", 3}, 3);
  EXPECT_EQ(after_gap[0].frame, 3);
  EXPECT_EQ(after_gap[1].frame, 3);
  EXPECT_FALSE(after_gap[1].valid);
  auto next = w.Push({"A", 4}, 4);
  EXPECT_EQ(next[0].frame, 3);
  EXPECT_FALSE(next[0].valid);
  EXPECT_EQ(next[1].frame, 3);
  EXPECT_TRUE(next[1].valid);
  EXPECT_EQ(next[2].frame, 4);
}

TEST(FrameWindowTest, ClearForgetsEverything) {
  FrameWindow<int> w(3);
  w.Push({"A", 0}, 0);
  w.Push({"A", 1}, 1);
  w.Clear();
  EXPECT_EQ(w.held(), 0);
  auto v = w.Push({"A", 2}, 2);  // adjacent to what was cleared, but nothing is held
  for (const auto& slot : v) EXPECT_EQ(slot.frame, 2);
}

}  // namespace
}  // namespace tbp::stages
