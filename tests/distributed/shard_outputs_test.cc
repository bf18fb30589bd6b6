// Sharding a split by scene and merging the shards' manifests back into one run's.
#include "core/shard_outputs.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>

#include "data/nuscenes/shards.h"

namespace tbp {
namespace {

namespace fs = std::filesystem;

TEST(SceneShardsTest, LargestScenesFirstEachToTheLightestShard) {
  // Scenes of 3, 7, 4, 5, 3 samples into 2 shards, largest first: 7 -> 0 (7 | 0), 5 -> 1
  // (7 | 5), 4 -> 1 (7 | 9), the first 3 -> 0 (10 | 9), the last 3 -> 1 (10 | 12).
  EXPECT_EQ(nuscenes::AssignScenesToShards({3, 7, 4, 5, 3}, 2), (std::vector<int>{0, 0, 1, 1, 1}));
  EXPECT_EQ(nuscenes::AssignScenesToShards({4, 4}, 1), (std::vector<int>{0, 0}));
  EXPECT_EQ(nuscenes::AssignScenesToShards({2}, 3), (std::vector<int>{0}));
}

TEST(SceneShardsTest, EveryShardIsWithinOneSceneOfTheOthers) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<int64_t> counts(1 + rng() % 40);
    for (auto& c : counts) c = 1 + rng() % 40;  // nuScenes scenes have about 40 samples
    const int shards = 1 + static_cast<int>(rng() % 8);
    const std::vector<int> owner = nuscenes::AssignScenesToShards(counts, shards);
    std::vector<int64_t> load(shards, 0);
    for (size_t s = 0; s < counts.size(); ++s) {
      ASSERT_GE(owner[s], 0);
      ASSERT_LT(owner[s], shards);
      load[owner[s]] += counts[s];
    }
    EXPECT_EQ(std::accumulate(load.begin(), load.end(), int64_t{0}),
              std::accumulate(counts.begin(), counts.end(), int64_t{0}));
    const int64_t largest = *std::max_element(counts.begin(), counts.end());
    EXPECT_LE(*std::max_element(load.begin(), load.end()) - *std::min_element(load.begin(), load.end()), largest)
        << "trial " << trial;
  }
}

TEST(ShardOutputsTest, NamesCarryTheShard) {
  EXPECT_EQ(ShardedName("manifest.jsonl", ShardId{1, 4}), "manifest.shard-1-of-4.jsonl");
  EXPECT_EQ(ShardedName("latency", ShardId{0, 2}), "latency.shard-0-of-2");
  EXPECT_EQ(ShardedName("metrics.json", ShardId{}), "metrics.json");
}

class ManifestMergeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tbp_manifest_merge_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // Scene A (2 samples) on shard 1, scene B (3 samples) on shard 0, in split order A, B.
    ASSERT_TRUE(WriteShardPlan(dir_.string(), 2,
                               {{"a0", "A", 1}, {"a1", "A", 1}, {"b0", "B", 0}, {"b1", "B", 0}, {"b2", "B", 0}})
                    .ok());
  }
  void WriteManifest(int shard, const std::vector<std::pair<std::string, bool>>& lines) {
    std::ofstream out(dir_ / ShardedName("manifest.jsonl", ShardId{shard, 2}));
    int64_t seq = 0;
    for (const auto& [token, done] : lines) {
      nlohmann::json j = {{"sequence", seq++}, {"sample_token", token}, {"status", done ? "done" : "failed"}};
      if (!done) j["reason"] = "image unreadable";
      out << j.dump() << "\n";
    }
  }
  std::vector<nlohmann::json> Merged() {
    std::vector<nlohmann::json> lines;
    std::ifstream in(dir_ / "manifest.jsonl");
    for (std::string line; std::getline(in, line);) lines.push_back(nlohmann::json::parse(line));
    return lines;
  }
  fs::path dir_;
};

TEST_F(ManifestMergeTest, EverySampleInSplitOrderWithItsShard) {
  WriteManifest(0, {{"b0", true}, {"b1", false}, {"b2", true}});
  WriteManifest(1, {{"a0", true}, {"a1", true}});
  auto merge = MergeShardManifests({dir_.string()}, dir_.string());
  ASSERT_TRUE(merge.ok()) << merge.status().message();
  EXPECT_EQ(merge->samples, 5);
  EXPECT_EQ(merge->done, 4);
  EXPECT_EQ(merge->failed, 1);
  EXPECT_EQ(merge->missing, 0);
  const auto lines = Merged();
  ASSERT_EQ(lines.size(), 5u);
  const std::vector<std::string> order = {"a0", "a1", "b0", "b1", "b2"};
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(lines[i]["sample_token"], order[i]);
    EXPECT_EQ(lines[i]["sequence"], static_cast<int64_t>(i));
    EXPECT_EQ(lines[i]["shard"], i < 2 ? 1 : 0);
  }
  EXPECT_EQ(lines[3]["reason"], "image unreadable");
}

TEST_F(ManifestMergeTest, ALostShardsSamplesAreFailedWithTheReason) {
  WriteManifest(0, {{"b0", true}, {"b2", true}});  // b1 never reported; shard 1 never finished
  auto merge = MergeShardManifests({dir_.string()}, dir_.string());
  ASSERT_TRUE(merge.ok()) << merge.status().message();
  EXPECT_EQ(merge->samples, 5);
  EXPECT_EQ(merge->done, 2);
  EXPECT_EQ(merge->failed, 3);
  EXPECT_EQ(merge->missing, 3);
  EXPECT_EQ(merge->shards_without_manifest, std::vector<int>{1});
  EXPECT_EQ(merge->Summary(), "5 samples in 2 shards: 2 done, 3 failed (3 never reported: shard 1 wrote no manifest)");
  const auto lines = Merged();
  EXPECT_EQ(lines[0]["status"], "failed");
  EXPECT_EQ(lines[0]["reason"], "shard 1 of 2 did not finish (no manifest.shard-1-of-2.jsonl)");
  EXPECT_EQ(lines[3]["reason"], "shard 0 finished without reporting this sample");
}

TEST_F(ManifestMergeTest, FoldersOfDifferentRunsAreRefused) {
  const fs::path other = dir_ / "other";
  ASSERT_TRUE(WriteShardPlan(other.string(), 2, {{"x", "X", 0}}).ok());
  auto merge = MergeShardManifests({dir_.string(), other.string()}, dir_.string());
  ASSERT_FALSE(merge.ok());
  EXPECT_NE(merge.status().message().find("these folders are shards of different runs"), std::string::npos);
  auto none = MergeShardManifests({(dir_ / "nothing").string()}, dir_.string());
  EXPECT_EQ(none.status().message(), "none of the folders has a shard_plan.json (was the run sharded?)");
}

}  // namespace
}  // namespace tbp
