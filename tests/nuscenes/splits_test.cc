// Standard split lists (docs/data.md) and custom splits from splits.json.
#include "data/nuscenes/splits.h"

#include <algorithm>
#include <fstream>
#include <set>

#include <gtest/gtest.h>

#include "tests/nuscenes/fixture.h"

namespace tbp::nuscenes {
namespace {

using testing::FreshDir;
using testing::kVersion;
using testing::MakeFixture;

bool Contains(const std::vector<std::string>& v, const std::string& s) {
  return std::find(v.begin(), v.end(), s) != v.end();
}

TEST(SplitsTest, StandardCountsMatchTheDevkit) {
  EXPECT_EQ(StandardSplitScenes("train").size(), 700u);
  EXPECT_EQ(StandardSplitScenes("val").size(), 150u);
  EXPECT_EQ(StandardSplitScenes("test").size(), 150u);
  EXPECT_EQ(StandardSplitScenes("mini_train").size(), 8u);
  EXPECT_EQ(StandardSplitScenes("mini_val").size(), 2u);
  std::set<std::string> all;
  for (const char* s : {"train", "val", "test"}) {
    for (const auto& n : StandardSplitScenes(s)) all.insert(n);
  }
  EXPECT_EQ(all.size(), 1000u);  // the devkit's assert: 1000 unique names
  EXPECT_TRUE(StandardSplitScenes("nope").empty());
}

TEST(SplitsTest, StandardMembership) {
  const auto train = StandardSplitScenes("train");
  const auto val = StandardSplitScenes("val");
  const auto mini_train = StandardSplitScenes("mini_train");
  const auto mini_val = StandardSplitScenes("mini_val");
  EXPECT_TRUE(Contains(mini_train, "scene-0061"));
  EXPECT_TRUE(Contains(train, "scene-0061"));
  // mini_train holds val scenes of the full split: the lists are independent.
  EXPECT_TRUE(Contains(mini_train, "scene-0553"));
  EXPECT_TRUE(Contains(val, "scene-0553"));
  EXPECT_FALSE(Contains(train, "scene-0553"));
  EXPECT_TRUE(Contains(mini_val, "scene-0103"));
  EXPECT_TRUE(Contains(val, "scene-0916"));
  EXPECT_EQ(train.front(), "scene-0001");
  EXPECT_EQ(train.back(), "scene-1110");
  EXPECT_FALSE(Contains(train, "scene-0003"));  // a val scene between train ranges
  EXPECT_TRUE(Contains(val, "scene-0003"));
  EXPECT_FALSE(Contains(train, "scene-0077"));  // test
}

TEST(SplitsTest, UnknownSplitListsTheKnownOnes) {
  Splits splits;
  auto s = splits.Scenes("trian");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kNotFound);
  EXPECT_NE(s.status().message().find("mini_train, mini_val, test, train, val"), std::string::npos) << s.status();
}

TEST(SplitsTest, SplitScenesResolvedAgainstTheVersion) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  auto db = Database::Load(root, kVersion);
  ASSERT_TRUE(db.ok()) << db.status();
  auto splits = Splits::Load(root, kVersion);
  ASSERT_TRUE(splits.ok()) << splits.status();
  // mini_val = scene-0103 (present) + scene-0916 (absent): reported.
  auto mini_val = SplitSceneRows(**db, *splits, "mini_val");
  ASSERT_FALSE(mini_val.ok());
  EXPECT_NE(mini_val.status().message().find("1 of 2 scenes are not in v1.0-mini: scene-0916"), std::string::npos)
      << mini_val.status();
}

TEST(SplitsTest, CustomSplitsJsonReplacesAndAdds) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  std::ofstream(root + "/" + kVersion + "/splits.json")
      << R"({"train": ["scene-0103"], "val": ["scene-0061"], "tiny": ["scene-0061", "scene-0103"]})";
  auto db = Database::Load(root, kVersion);
  ASSERT_TRUE(db.ok()) << db.status();
  auto splits = Splits::Load(root, kVersion);
  ASSERT_TRUE(splits.ok()) << splits.status();
  EXPECT_TRUE(splits->IsCustom("train"));
  EXPECT_FALSE(splits->IsCustom("mini_train"));
  EXPECT_EQ(splits->Names(), (std::vector<std::string>{"mini_train", "mini_val", "test", "tiny", "train", "val"}));
  auto train = SplitSceneRows(**db, *splits, "train");
  ASSERT_TRUE(train.ok()) << train.status();
  ASSERT_EQ(train->size(), 1u);
  EXPECT_EQ((*db)->scene((*train)[0]).name, "scene-0103");
  auto tiny = SplitSceneRows(**db, *splits, "tiny");
  ASSERT_TRUE(tiny.ok()) << tiny.status();
  EXPECT_EQ(tiny->size(), 2u);
  // Standard splits still there: mini_train has scene-0061 of the 8.
  auto mini = splits->Scenes("mini_train");
  ASSERT_TRUE(mini.ok());
  EXPECT_EQ(mini->size(), 8u);
}

TEST(SplitsTest, MalformedSplitsJson) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  const std::string path = root + "/" + kVersion + "/splits.json";
  std::ofstream(path) << "{\"train\": [\"scene-0061\",]}";
  auto bad = Splits::Load(root, kVersion);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(path + ":1:"), std::string::npos) << bad.status();
  std::ofstream(path) << R"({"train": "scene-0061"})";
  auto wrong = Splits::Load(root, kVersion);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("split 'train': expected a list of scene names"), std::string::npos)
      << wrong.status();
}

}  // namespace
}  // namespace tbp::nuscenes
