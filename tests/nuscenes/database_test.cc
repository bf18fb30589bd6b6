// Database::Load on the fixture: counts, chain order, camera order, views, windows, and
// the errors Load gives for bad roots.
#include "data/nuscenes/database.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "data/nuscenes/pose.h"
#include "data/nuscenes/windows.h"
#include "tests/nuscenes/fixture.h"

namespace tbp::nuscenes {
namespace {

using testing::FreshDir;
using testing::kVersion;
using testing::MakeFixture;

std::unique_ptr<Database> LoadOrDie(const std::string& root) {
  auto db = Database::Load(root, kVersion);
  EXPECT_TRUE(db.ok()) << db.status();
  return db.ok() ? std::move(db).value() : nullptr;
}

TEST(DatabaseTest, LoadsAllTablesWithCounts) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  const Tables& t = db->tables();
  EXPECT_EQ(t.scene.size(), 2u);
  EXPECT_EQ(t.sample.size(), 8u);
  EXPECT_EQ(t.sample_data.size(), 8u * 7);
  EXPECT_EQ(t.ego_pose.size(), 8u * 7);
  EXPECT_EQ(t.sensor.size(), 7u);
  EXPECT_EQ(t.calibrated_sensor.size(), 14u);
  EXPECT_EQ(t.log.size(), 2u);
  EXPECT_EQ(t.map.size(), 2u);
  EXPECT_EQ(t.visibility.size(), 4u);
  EXPECT_EQ(t.category.size(), 3u);
  EXPECT_EQ(t.attribute.size(), 2u);
  EXPECT_EQ(t.instance.size(), 3u);
  EXPECT_EQ(t.sample_annotation.size(), 4u + 2 + 3);
}

TEST(DatabaseTest, ScenesFollowTheNextChainNotFileOrder) {
  const std::string root = FreshDir();
  const auto fx = MakeFixture();
  fx.Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  for (int s = 0; s < 2; ++s) {
    const Row scene = db->Find(Table::kScene, fx.scenes[s]);
    ASSERT_NE(scene, kNoRow);
    const auto& order = db->SceneSamples(scene);
    ASSERT_EQ(order.size(), 4u);
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(db->Str(db->sample(order[k]).token), fx.scene_samples[s][k]) << "scene " << s << " key " << k;
      EXPECT_EQ(db->PositionInScene(order[k]), k);
      EXPECT_EQ(db->SceneOf(order[k]), scene);
    }
  }
  EXPECT_EQ(db->FindSceneByName("scene-0103"), db->Find(Table::kScene, fx.scenes[1]));
  EXPECT_EQ(db->FindSceneByName("scene-9999"), kNoRow);
}

TEST(DatabaseTest, CamerasInProjectOrderWithCalibrationAndPose) {
  const std::string root = FreshDir();
  const auto fx = MakeFixture();
  fx.Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  const std::string& token = fx.scene_samples[0][2];
  const Row sample = db->Find(Table::kSample, token);
  ASSERT_NE(sample, kNoRow);
  for (int c = 0; c < kNumCameras; ++c) {
    const CameraFrame cam = db->Camera(sample, c);
    EXPECT_EQ(cam.channel, kCameraChannels[c]);
    EXPECT_EQ(db->Str(cam.sample_data->token), fx.key_frames.at(token)[c]);
    ASSERT_TRUE(cam.calibrated_sensor->has_intrinsic);
    EXPECT_DOUBLE_EQ(cam.calibrated_sensor->camera_intrinsic[0], 1266.4 + c);  // fx, row-major
    EXPECT_DOUBLE_EQ(cam.calibrated_sensor->camera_intrinsic[2], 816.3);       // cx
    EXPECT_EQ(cam.ego_pose->timestamp, cam.sample_data->timestamp);
    const auto path = db->FilePath(*cam.sample_data);
    ASSERT_TRUE(path.ok()) << path.status();
    EXPECT_TRUE(std::filesystem::exists(*path));
  }
  // CAM_BACK looks backwards: its optical axis is ego -x.
  const Eigen::Vector3d axis =
      SensorToEgo(*db->Camera(sample, 3).calibrated_sensor).rotation * Eigen::Vector3d(0, 0, 1);
  EXPECT_NEAR(axis.x(), -1.0, 1e-9);
  // LIDAR_TOP key frame and its ego pose (the BEV frame): key frame 2 of scene 0 at x = 10.
  EXPECT_EQ(db->Str(db->Lidar(sample).token), fx.key_frames.at(token)[6]);
  EXPECT_DOUBLE_EQ(db->LidarEgoPose(sample).translation[0], 10.0);
  EXPECT_EQ(db->Lidar(sample).fileformat, "pcd");
}

TEST(DatabaseTest, SweepsLeaveTheKeyFrameViewAsItIs) {
  const std::string plain_root = FreshDir() + "/plain", sweeps_root = FreshDir() + "/sweeps";
  auto fx = MakeFixture();
  fx.Write(plain_root);
  for (int s = 0; s < 2; ++s) {
    for (int k = 0; k + 1 < 4; ++k) {
      for (int c = 0; c < 7; ++c) fx.AddSweep(s, k, c);
    }
  }
  fx.Write(sweeps_root);
  auto plain = LoadOrDie(plain_root), swept = LoadOrDie(sweeps_root);
  ASSERT_NE(plain, nullptr);
  ASSERT_NE(swept, nullptr);
  EXPECT_EQ(swept->tables().sample_data.size(), plain->tables().sample_data.size() + 2 * 3 * 7);
  ASSERT_EQ(swept->sample_count(), plain->sample_count());
  for (Row s = 0; s < plain->sample_count(); ++s) {
    const std::string token(plain->Str(plain->sample(s).token));
    const Row t = swept->Find(Table::kSample, token);
    ASSERT_NE(t, kNoRow) << token;
    for (int c = 0; c < kNumCameras; ++c) {
      const CameraFrame a = plain->Camera(s, c), b = swept->Camera(t, c);
      EXPECT_TRUE(b.sample_data->is_key_frame);
      EXPECT_EQ(swept->Str(b.sample_data->token), plain->Str(a.sample_data->token)) << token << " camera " << c;
      EXPECT_EQ(b.sample_data->filename, a.sample_data->filename);
      EXPECT_EQ(b.ego_pose->timestamp, a.ego_pose->timestamp);
      EXPECT_EQ(b.ego_pose->translation, a.ego_pose->translation);
    }
    EXPECT_EQ(swept->Str(swept->Lidar(t).token), plain->Str(plain->Lidar(s).token));
    EXPECT_EQ(swept->LidarEgoPose(t).translation, plain->LidarEgoPose(s).translation);
    EXPECT_EQ(swept->LidarEgoPose(t).rotation, plain->LidarEgoPose(s).rotation);
  }
}

TEST(DatabaseTest, AnnotationsWithInstanceCategoryAndVisibility) {
  const std::string root = FreshDir();
  const auto fx = MakeFixture();
  fx.Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  // Key frame 1 of scene 0 has the car and the pedestrian.
  const Row sample = db->Find(Table::kSample, fx.scene_samples[0][1]);
  const auto& anns = db->SampleAnnotations(sample);
  ASSERT_EQ(anns.size(), 2u);
  std::vector<std::string> categories;
  for (Row a : anns) {
    const AnnotationView v = db->Annotation(a);
    categories.emplace_back(v.category);
    EXPECT_EQ(v.visibility_level, "v40-60");  // token "2"
    EXPECT_EQ(v.instance->token, v.annotation->instance_token);
  }
  std::sort(categories.begin(), categories.end());
  EXPECT_EQ(categories, (std::vector<std::string>{"human.pedestrian.adult", "vehicle.car"}));
  EXPECT_TRUE(db->SampleAnnotations(db->Find(Table::kSample, fx.scene_samples[1][3])).empty());
}

TEST(DatabaseTest, WindowsAtSceneStartAndEnd) {
  const std::string root = FreshDir();
  const auto fx = MakeFixture(8);
  fx.Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  const auto& s0 = fx.scene_samples[0];
  // Default window T+1 = 3, T' = 4: only key frames 2 and 3 of 8 have one.
  auto w = WindowOf(*db, db->Find(Table::kSample, s0[2]));
  ASSERT_TRUE(w.ok()) << w.status();
  ASSERT_EQ(w->past.size(), 3u);
  ASSERT_EQ(w->future.size(), 4u);
  EXPECT_EQ(db->Str(db->sample(w->past[0]).token), s0[0]);
  EXPECT_EQ(db->Str(db->sample(w->present()).token), s0[2]);
  EXPECT_EQ(db->Str(db->sample(w->future[0]).token), s0[3]);
  EXPECT_EQ(db->Str(db->sample(w->future[3]).token), s0[6]);

  auto start = WindowOf(*db, db->Find(Table::kSample, s0[1]));
  ASSERT_FALSE(start.ok());
  EXPECT_NE(start.status().message().find("too close to the scene start"), std::string::npos) << start.status();
  EXPECT_NE(start.status().message().find(s0[1]), std::string::npos);
  auto end = WindowOf(*db, db->Find(Table::kSample, s0[4]));
  ASSERT_FALSE(end.ok());
  EXPECT_NE(end.status().message().find("too close to the scene end"), std::string::npos) << end.status();

  const std::vector<Row> scenes = {db->FindSceneByName("scene-0061"), db->FindSceneByName("scene-0103")};
  const WindowedSamples ws = SamplesWithFullWindow(*db, scenes);
  ASSERT_EQ(ws.samples.size(), 4u);
  EXPECT_EQ(db->Str(db->sample(ws.samples[0]).token), s0[2]);
  EXPECT_EQ(db->Str(db->sample(ws.samples[1]).token), s0[3]);
  EXPECT_EQ(db->Str(db->sample(ws.samples[2]).token), fx.scene_samples[1][2]);
  EXPECT_EQ(ws.skipped.size(), 12u);
  EXPECT_EQ(ws.skipped[0].token, s0[0]);
}

TEST(DatabaseTest, SceneShorterThanTheWindowIsSaidSo) {
  const std::string root = FreshDir();
  MakeFixture(4).Write(root);
  auto db = LoadOrDie(root);
  ASSERT_NE(db, nullptr);
  const WindowedSamples ws = SamplesWithFullWindow(*db, {db->FindSceneByName("scene-0061")});
  EXPECT_TRUE(ws.samples.empty());
  ASSERT_EQ(ws.skipped.size(), 4u);
  EXPECT_NE(ws.skipped[0].reason.find("scene shorter than the window"), std::string::npos) << ws.skipped[0].reason;
  // A window that fits: 2 past (with the present) and 1 future keeps key frames 1 and 2.
  const WindowedSamples small = SamplesWithFullWindow(*db, {db->FindSceneByName("scene-0061")}, {2, 1});
  ASSERT_EQ(small.samples.size(), 2u);
  EXPECT_EQ(db->PositionInScene(small.samples[0]), 1);
}

TEST(DatabaseTest, DanglingKeyFailsTheLoadNamingTableTokenField) {
  const std::string root = FreshDir();
  auto fx = MakeFixture();
  const std::string sd = fx.key_frames.at(fx.scene_samples[0][0])[0];
  fx.Record("sample_data", sd)["ego_pose_token"] = "feedfeedfeedfeedfeedfeedfeedfeed";
  fx.Write(root);
  auto db = Database::Load(root, kVersion);
  ASSERT_FALSE(db.ok());
  const std::string& m = db.status().message();
  EXPECT_NE(m.find("sample_data " + sd + " ego_pose_token: unknown ego_pose token"), std::string::npos) << m;
}

TEST(DatabaseTest, MalformedJsonNamesFileLineColumn) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  const std::string path = root + "/" + kVersion + "/scene.json";
  std::ofstream(path) << "[\n  {\"token\": \"a\",\n   \"name\" \"scene-0061\"}\n]\n";
  auto db = Database::Load(root, kVersion);
  ASSERT_FALSE(db.ok());
  // The parser stops after the unexpected token: the string literal ending at column 22.
  EXPECT_NE(db.status().message().find(path + ":3:22:"), std::string::npos) << db.status();
}

TEST(DatabaseTest, MissingTableAndMissingVersion) {
  const std::string root = FreshDir();
  MakeFixture().Write(root);
  const std::string path = root + "/" + kVersion + "/instance.json";
  std::filesystem::remove(path);
  auto db = Database::Load(root, kVersion);
  ASSERT_FALSE(db.ok());
  EXPECT_NE(db.status().message().find("missing table file " + path), std::string::npos) << db.status();

  auto none = Database::Load(root, "v1.0-trainval");
  ASSERT_FALSE(none.ok());
  EXPECT_EQ(none.status().code(), StatusCode::kNotFound);
  EXPECT_NE(none.status().message().find("v1.0-trainval"), std::string::npos);
}

}  // namespace
}  // namespace tbp::nuscenes
