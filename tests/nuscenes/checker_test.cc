// The format checker: clean on the fixture, and each seeded corruption is reported with
// its table, token and field.
#include "data/nuscenes/checker.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "data/nuscenes/database.h"
#include "data/nuscenes/file_checks.h"
#include "tests/nuscenes/fixture.h"

namespace tbp::nuscenes {
namespace {

using nlohmann::json;
using testing::Fixture;
using testing::FreshDir;
using testing::kVersion;
using testing::MakeFixture;

std::string Dump(const std::vector<Problem>& problems) {
  return problems.empty() ? "(no problems)" : FormatProblems(problems, 50);
}

// The problems reported for (table, token, field), whose message contains `text`.
bool Has(const std::vector<Problem>& problems, const std::string& table, const std::string& token,
         const std::string& field, const std::string& text) {
  for (const auto& p : problems) {
    if (p.table == table && p.token == token && p.field == field && p.message.find(text) != std::string::npos) {
      return true;
    }
  }
  return false;
}

class CheckerTest : public ::testing::Test {
 protected:
  std::vector<Problem> Check() {
    fx_.Write(root_);
    return CheckDataset(root_, kVersion);
  }
  std::string Sd(int scene, int key, int channel) { return fx_.key_frames.at(fx_.scene_samples[scene][key])[channel]; }

  std::string root_ = FreshDir();
  Fixture fx_ = MakeFixture();
};

TEST_F(CheckerTest, CleanFixtureHasNoProblems) {
  const auto problems = Check();
  EXPECT_TRUE(problems.empty()) << Dump(problems);
}

TEST_F(CheckerTest, DanglingForeignKey) {
  fx_.Record("sample_data", Sd(0, 1, 2))["calibrated_sensor_token"] = "0badc0de0badc0de0badc0de0badc0de";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 1, 2), "calibrated_sensor_token",
                  "unknown calibrated_sensor token '0badc0de0badc0de0badc0de0badc0de'"))
      << Dump(p);
  // Load refuses the same root; the checker still lists the problem (it does not need Load).
  EXPECT_FALSE(Database::Load(root_, kVersion).ok());
}

TEST_F(CheckerTest, DanglingInstanceCategory) {
  fx_.Record("instance", fx_.instances[1])["category_token"] = "missing";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "instance", fx_.instances[1], "category_token", "unknown category token")) << Dump(p);
}

TEST_F(CheckerTest, DuplicateToken) {
  auto& attrs = fx_.tables["attribute"];
  const std::string first = attrs[0]["token"];
  attrs[1]["token"] = first;
  const auto p = Check();
  EXPECT_TRUE(Has(p, "attribute", first, "token", "duplicate token (rows 0 and 1)")) << Dump(p);
}

// Tokens name output folders (<out>/<token>/), so each must be a safe file name; Unicode is fine.
TEST_F(CheckerTest, TokensThatCannotNameAFolder) {
  auto& attrs = fx_.tables["attribute"];
  const size_t first = attrs.size();  // new rows, so that no reference to them dangles
  const std::vector<std::string> tokens = {"../../outside", "..", std::string(129, 'a'), "tab\there",
                                           "attribut-\u00e9-\U0001F697"};  // UTF-8: a Latin letter and a car
  for (const std::string& token : tokens) {
    attrs.push_back({{"token", token}, {"name", "extra"}, {"description", ""}});
  }
  const auto row = [&](size_t i) { return "#" + std::to_string(first + i); };
  const auto p = Check();
  EXPECT_TRUE(Has(p, "attribute", row(0), "token", "token '../../outside' cannot name a folder: it contains '/'"))
      << Dump(p);
  EXPECT_TRUE(Has(p, "attribute", row(1), "token", "token '..' cannot name a folder")) << Dump(p);
  EXPECT_TRUE(Has(p, "attribute", row(2), "token",
                  "token of 129 bytes ('aaaaaaaaaaaaaaaa...'): tokens name output "
                  "folders, so at most 128 bytes"))
      << Dump(p);
  EXPECT_TRUE(Has(p, "attribute", row(3), "token", "control character 9")) << Dump(p);
  EXPECT_EQ(p.size(), 4u) << Dump(p);  // the Unicode token (row 4) is fine
  for (const auto& problem : p) EXPECT_NE(problem.token, "attribut-\u00e9-\U0001F697") << Dump(p);
  EXPECT_FALSE(Database::Load(root_, kVersion).ok());
}

TEST_F(CheckerTest, MissingImageFile) {
  fx_.Write(root_);
  const std::string filename = fx_.Record("sample_data", Sd(1, 2, 4))["filename"];
  std::filesystem::remove(root_ + "/" + filename);
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "sample_data", Sd(1, 2, 4), "filename", "file not found: " + root_ + "/" + filename)) << Dump(p);
  EXPECT_EQ(p.size(), 1u) << Dump(p);
}

TEST_F(CheckerTest, EmptyImageFile) {
  fx_.Write(root_);
  const std::string filename = fx_.Record("sample_data", Sd(0, 0, 0))["filename"];
  std::ofstream(root_ + "/" + filename, std::ios::trunc).close();
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 0, 0), "filename", "empty file")) << Dump(p);
}

TEST_F(CheckerTest, PathEscapingTheDataroot) {
  fx_.Record("sample_data", Sd(0, 2, 1))["filename"] = "samples/../../outside.jpg";
  fx_.Record("sample_data", Sd(0, 3, 1))["filename"] = "/etc/hostname";
  fx_.Record("map", fx_.maps[0])["filename"] = "../maps/x.png";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 2, 1), "filename", "escapes the dataroot")) << Dump(p);
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 3, 1), "filename", "absolute path")) << Dump(p);
  EXPECT_TRUE(Has(p, "map", fx_.maps[0], "filename", "escapes the dataroot")) << Dump(p);
}

TEST_F(CheckerTest, MissingMapPng) {
  fx_.Write(root_);
  std::filesystem::remove(root_ + "/" + std::string(fx_.Record("map", fx_.maps[1])["filename"]));
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "map", fx_.maps[1], "filename", "file not found")) << Dump(p);
}

TEST_F(CheckerTest, NanQuaternion) {
  // nlohmann-json writes NaN as null; Python's NaN literal is malformed JSON (tested below).
  const std::string pose = fx_.Record("sample_data", Sd(0, 0, 3))["ego_pose_token"];
  fx_.Record("ego_pose", pose)["rotation"] = json::array({nullptr, 0.0, 0.0, 1.0});
  const auto p = Check();
  EXPECT_TRUE(Has(p, "ego_pose", pose, "rotation", "not finite")) << Dump(p);
}

TEST_F(CheckerTest, ZeroQuaternion) {
  auto& cs = fx_.tables["calibrated_sensor"][3];
  cs["rotation"] = json::array({0.0, 0.0, 0.0, 0.0});
  const auto p = Check();
  EXPECT_TRUE(Has(p, "calibrated_sensor", cs["token"], "rotation", "zero norm")) << Dump(p);
}

TEST_F(CheckerTest, NonUnitQuaternion) {
  auto& ann = fx_.tables["sample_annotation"][2];
  ann["rotation"] = json::array({1.0, 0.0, 0.0, 0.01});
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_annotation", ann["token"], "rotation", "is not 1")) << Dump(p);
}

TEST_F(CheckerTest, BrokenPrevNextChain) {
  const std::string s1 = fx_.scene_samples[0][1], s2 = fx_.scene_samples[0][2];
  fx_.Record("sample", s2)["prev"] = fx_.scene_samples[0][0];  // s1.next = s2 but s2.prev = s0
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample", s2, "prev", "but " + s1 + ".next points here")) << Dump(p);
}

TEST_F(CheckerTest, NonIncreasingTimestamp) {
  const int64_t t0 = fx_.Record("sample_data", Sd(1, 0, 6))["timestamp"];
  fx_.Record("sample_data", Sd(1, 1, 6))["timestamp"] = t0;
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", Sd(1, 1, 6), "timestamp", "does not increase")) << Dump(p);
}

TEST_F(CheckerTest, MissingCamera) {
  fx_.Record("sample_data", Sd(0, 1, 3))["is_key_frame"] = false;  // CAM_BACK becomes a sweep
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample", fx_.scene_samples[0][1], "data[CAM_BACK]", "no key-frame sample_data")) << Dump(p);
  EXPECT_EQ(p.size(), 1u) << Dump(p);
}

TEST_F(CheckerTest, MissingLidarTop) {
  fx_.Record("sample_data", Sd(1, 3, 6))["is_key_frame"] = false;
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample", fx_.scene_samples[1][3], "data[LIDAR_TOP]", "no key-frame sample_data")) << Dump(p);
}

TEST_F(CheckerTest, SecondKeyFrameOfAChannel) {
  fx_.Record("sample_data", Sd(0, 1, 5))["sample_token"] = fx_.scene_samples[0][2];
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample", fx_.scene_samples[0][1], "data[CAM_FRONT_LEFT]", "no key-frame")) << Dump(p);
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 2, 5), "is_key_frame", "second key frame of CAM_FRONT_LEFT") ||
              Has(p, "sample_data", Sd(0, 1, 5), "is_key_frame", "second key frame of CAM_FRONT_LEFT"))
      << Dump(p);
}

TEST_F(CheckerTest, SweepsBetweenKeyFramesAreClean) {
  for (int c = 0; c < 7; ++c) {
    fx_.AddSweep(0, 0, c);
    fx_.AddSweep(0, 0, c);  // two in one interval
    fx_.AddSweep(1, 2, c);
  }
  fx_.Write(root_);
  CheckSummary summary;
  const auto p = CheckDataset(root_, kVersion, ImageCheckOptions{}, &summary);
  EXPECT_TRUE(p.empty()) << Dump(p);
  EXPECT_EQ(summary.key_frames, 8 * 7);
  EXPECT_EQ(summary.sweeps, 3 * 7);
  EXPECT_EQ(summary.samples, 8);
  EXPECT_TRUE(Database::Load(root_, kVersion).ok());
}

TEST_F(CheckerTest, SweepFileEscapingTheDataroot) {
  const std::string sweep = fx_.AddSweep(0, 1, 2);
  fx_.Record("sample_data", sweep)["filename"] = "../x.jpg";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", sweep, "filename", "path escapes the dataroot through '..': '../x.jpg'"))
      << Dump(p);
  EXPECT_EQ(p.size(), 1u) << Dump(p);
}

TEST_F(CheckerTest, MissingSweepFile) {
  const std::string sweep = fx_.AddSweep(1, 0, 6);
  fx_.Write(root_);
  const std::string filename = fx_.Record("sample_data", sweep)["filename"];
  ASSERT_EQ(filename.rfind("sweeps/LIDAR_TOP/", 0), 0u) << filename;
  std::filesystem::remove(root_ + "/" + filename);
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "sample_data", sweep, "filename", "file not found: " + root_ + "/" + filename)) << Dump(p);
  EXPECT_EQ(p.size(), 1u) << Dump(p);
}

TEST_F(CheckerTest, KeyFramesThatSkipTheirSweep) {
  // Key frames 1 and 2 link to each other, consistently; the sweep between them hangs alone.
  const std::string sweep = fx_.AddSweep(0, 1, 0);
  fx_.Record("sample_data", Sd(0, 1, 0))["next"] = Sd(0, 2, 0);
  fx_.Record("sample_data", Sd(0, 2, 0))["prev"] = Sd(0, 1, 0);
  fx_.Record("sample_data", sweep)["prev"] = "";
  fx_.Record("sample_data", sweep)["next"] = "";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", sweep, "prev",
                  "a second chain of its sensor starts here in scene scene-0061 (the chain starts at " + Sd(0, 0, 0)))
      << Dump(p);
  EXPECT_EQ(p.size(), 1u) << Dump(p);
}

TEST_F(CheckerTest, SweepOfAnotherScene) {
  const std::string sweep = fx_.AddSweep(0, 1, 4);
  fx_.Record("sample_data", sweep)["sample_token"] = fx_.scene_samples[1][2];
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 1, 4), "next", "links to a row of another sensor or scene")) << Dump(p);
  EXPECT_TRUE(Has(p, "sample_data", sweep, "next", "links to a row of another sensor or scene")) << Dump(p);
}

// nuScenes allows both: an object may have no lidar point, and may leave the annotated area and
// come back, so its chain skips samples.
TEST_F(CheckerTest, AnnotationWithoutLidarPointsAndInstanceThatComesBackAreClean) {
  // The car of scene 0 is annotated in every key frame: drop key frame 1's and relink.
  const json& inst = fx_.Record("instance", fx_.instances[0]);
  const std::string first = inst["first_annotation_token"];
  const std::string second = fx_.Record("sample_annotation", first)["next"];
  const std::string third = fx_.Record("sample_annotation", second)["next"];
  auto& rows = fx_.tables["sample_annotation"];
  rows.erase(rows.begin() + fx_.Find("sample_annotation", second));
  fx_.Record("sample_annotation", first)["next"] = third;
  fx_.Record("sample_annotation", third)["prev"] = first;
  fx_.Record("instance", fx_.instances[0])["nbr_annotations"] = 3;
  fx_.Record("sample_annotation", third)["num_lidar_pts"] = 0;
  fx_.Record("sample_annotation", third)["num_radar_pts"] = 0;
  const auto p = Check();
  EXPECT_TRUE(p.empty()) << Dump(p);
  auto db = Database::Load(root_, kVersion);
  ASSERT_TRUE(db.ok()) << db.status();
  EXPECT_EQ((*db)->SampleAnnotations((*db)->Find(Table::kSample, fx_.scene_samples[0][1])).size(), 1u);
  EXPECT_EQ((*db)->SampleAnnotations((*db)->Find(Table::kSample, fx_.scene_samples[0][2])).size(), 2u);
}

TEST_F(CheckerTest, EmptyMapTable) {
  fx_.tables["map"] = json::array();
  const auto p = Check();
  EXPECT_TRUE(Has(p, "map", "", "", "the map table is empty")) << Dump(p);
  EXPECT_TRUE(Has(p, "log", fx_.logs[0], "token", "log is in no map's log_tokens")) << Dump(p);
}

TEST_F(CheckerTest, LogInNoMap) {
  fx_.Record("map", fx_.maps[1])["log_tokens"] = json::array();
  const auto p = Check();
  EXPECT_TRUE(Has(p, "log", fx_.logs[1], "token", "log is in no map's log_tokens")) << Dump(p);
  EXPECT_FALSE(Has(p, "log", fx_.logs[0], "token", "")) << Dump(p);
}

TEST_F(CheckerTest, MapWithoutLogTokens) {
  fx_.Record("map", fx_.maps[0]).erase("log_tokens");
  const auto p = Check();
  EXPECT_TRUE(Has(p, "map", fx_.maps[0], "log_tokens", "missing field")) << Dump(p);
}

TEST_F(CheckerTest, MalformedJsonFileLineColumn) {
  fx_.Write(root_);
  const std::string path = root_ + "/" + kVersion + "/visibility.json";
  std::ofstream(path, std::ios::trunc) << "[\n {\"token\": \"1\", \"level\": NaN}\n]\n";
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "visibility", "", "", path + ":2:")) << Dump(p);
  // The other tables are still checked: a dangling visibility is reported too.
  EXPECT_TRUE(Has(p, "sample_annotation", fx_.tables["sample_annotation"][1]["token"], "visibility_token",
                  "unknown visibility token"))
      << Dump(p);
}

TEST_F(CheckerTest, MissingTableFile) {
  fx_.Write(root_);
  const std::string path = root_ + "/" + kVersion + "/attribute.json";
  std::filesystem::remove(path);
  const auto p = CheckDataset(root_, kVersion);
  EXPECT_TRUE(Has(p, "attribute", "", "", "missing table file " + path)) << Dump(p);
}

TEST_F(CheckerTest, MissingVersionFolder) {
  fx_.Write(root_);
  const auto p = CheckDataset(root_, "v1.0-trainval");
  ASSERT_EQ(p.size(), 1u) << Dump(p);
  EXPECT_EQ(p[0].table, "v1.0-trainval");
  EXPECT_NE(p[0].message.find("no such version folder"), std::string::npos);
}

TEST_F(CheckerTest, WrongFieldTypeAndMissingField) {
  const std::string s = fx_.scene_samples[0][3];
  fx_.Record("sample", s)["timestamp"] = "soon";
  fx_.Record("scene", fx_.scenes[1]).erase("name");
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample", s, "timestamp", "expected an integer, got string")) << Dump(p);
  EXPECT_TRUE(Has(p, "scene", fx_.scenes[1], "name", "missing field")) << Dump(p);
}

TEST_F(CheckerTest, RowWithoutTokenIsNamedByPosition) {
  fx_.tables["category"][2].erase("token");
  const auto p = Check();
  EXPECT_TRUE(Has(p, "category", "#2", "token", "missing field")) << Dump(p);
}

TEST_F(CheckerTest, SceneChainCountsAndEnds) {
  fx_.Record("scene", fx_.scenes[0])["nbr_samples"] = 5;
  fx_.Record("scene", fx_.scenes[1])["last_sample_token"] = fx_.scene_samples[1][2];
  const auto p = Check();
  EXPECT_TRUE(Has(p, "scene", fx_.scenes[0], "nbr_samples", "is 5 but the chain has 4")) << Dump(p);
  EXPECT_TRUE(Has(p, "scene", fx_.scenes[1], "last_sample_token", "ends at " + fx_.scene_samples[1][3])) << Dump(p);
}

TEST_F(CheckerTest, InstanceAnnotationCount) {
  fx_.Record("instance", fx_.instances[2])["nbr_annotations"] = 2;
  const auto p = Check();
  EXPECT_TRUE(Has(p, "instance", fx_.instances[2], "nbr_annotations", "is 2 but the chain has 3")) << Dump(p);
}

TEST_F(CheckerTest, CameraWithoutIntrinsicAndUnknownLocation) {
  auto& cs = fx_.tables["calibrated_sensor"][0];  // CAM_FRONT of log 0
  cs["camera_intrinsic"] = json::array();
  fx_.Record("log", fx_.logs[1])["location"] = "atlantis";
  const auto p = Check();
  EXPECT_TRUE(Has(p, "calibrated_sensor", cs["token"], "camera_intrinsic", "a camera needs a 3x3 intrinsic"))
      << Dump(p);
  EXPECT_TRUE(Has(p, "log", fx_.logs[1], "location", "'atlantis' is not a nuScenes location")) << Dump(p);
}

TEST_F(CheckerTest, ReportsAllProblemsNotOnlyTheFirst) {
  fx_.Record("sample_data", Sd(0, 0, 0))["ego_pose_token"] = "nope";
  fx_.tables["ego_pose"][5]["rotation"] = json::array({0.0, 0.0, 0.0, 0.0});
  fx_.Record("sample_data", Sd(1, 0, 1))["is_key_frame"] = false;
  const auto p = Check();
  EXPECT_TRUE(Has(p, "sample_data", Sd(0, 0, 0), "ego_pose_token", "unknown ego_pose token")) << Dump(p);
  EXPECT_TRUE(Has(p, "ego_pose", fx_.tables["ego_pose"][5]["token"], "rotation", "zero norm")) << Dump(p);
  EXPECT_TRUE(Has(p, "sample", fx_.scene_samples[1][0], "data[CAM_FRONT_RIGHT]", "no key-frame")) << Dump(p);
  EXPECT_EQ(p.size(), 3u) << Dump(p);
}

TEST(RelativePathTest, Cases) {
  EXPECT_FALSE(RelativePathProblem("samples/CAM_FRONT/a.jpg").has_value());
  EXPECT_NE(RelativePathProblem("samples/../sweeps/a.jpg").value_or(""), "");  // no '..' at all
  EXPECT_NE(RelativePathProblem("samples/../sweeps/a.jpg").value_or("").find("'..' component"), std::string::npos);
  EXPECT_FALSE(RelativePathProblem("./maps/a.png").has_value());
  EXPECT_TRUE(RelativePathProblem("").has_value());
  EXPECT_TRUE(RelativePathProblem("/abs/a.jpg").has_value());
  EXPECT_TRUE(RelativePathProblem("..").has_value());
  EXPECT_TRUE(RelativePathProblem("a/../../b").has_value());
}

TEST(RelativePathTest, DataFilePathJoinsSafeNamesAndRefusesTheRest) {
  auto ok = DataFilePath("/data/nuscenes", "samples/CAM_FRONT/a.jpg");
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_EQ(*ok, "/data/nuscenes/samples/CAM_FRONT/a.jpg");
  for (const char* bad : {"../outside.jpg", "../../../../etc/passwd", "/etc/passwd", "samples/../x.jpg", ""}) {
    auto refused = DataFilePath("/data/nuscenes", bad);
    ASSERT_FALSE(refused.ok()) << bad;
    EXPECT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
    EXPECT_NE(refused.status().message().find(std::string("filename '") + bad + "'"), std::string::npos)
        << refused.status();
  }
}

}  // namespace
}  // namespace tbp::nuscenes
