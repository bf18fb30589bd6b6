// `tbp generate --sweeps`: two worlds of one seed, one with sweeps and one without. The sweeps
// world passes the checker, has every sensor's non-key frames at their rates, each chain runs
// from the scene's first key frame to its last through them; and its key frames, tables,
// files and labels are those of the world without sweeps.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data/labels/dataset_labels.h"
#include "data/labels/label_builder.h"
#include "data/nuscenes/channels.h"
#include "data/nuscenes/checker.h"
#include "data/nuscenes/database.h"
#include "data/nuscenes/windows.h"
#include "data/synthetic/generator.h"
#include "data/synthetic/sweeps.h"

namespace tbp::synthetic {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using nuscenes::Database;
using nuscenes::Row;
using nuscenes::SampleData;

constexpr int kScenes = 2;
constexpr int kSamples = 8;  // a full window (3 past + 4 future) for 2 samples per scene
constexpr int kChannels = nuscenes::kNumCameras + 1;

std::string ReadFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

int ExpectedSweeps(std::string_view channel) {
  return kScenes * (kSamples - 1) * (channel == nuscenes::kLidarChannel ? kLidarSweeps : kCameraSweeps);
}

// Both worlds, generated once for the suite; a failure is remembered and fails every test in
// SetUp (an assertion inside SetUpTestSuite would only mark the tests skipped).
class SweepsTest : public ::testing::Test {
 protected:
  static fs::path Dir(const std::string& name) {
    return fs::temp_directory_path() / ("tbp_sweeps_" + std::to_string(::getpid()) + "_" + name);
  }
  static void SetUpTestSuite() {
    setup_error_.clear();
    for (const bool sweeps : {false, true}) {
      GeneratorOptions o;
      o.out_dir = Dir(sweeps ? "sweeps" : "plain").string();
      o.num_scenes = kScenes;
      o.samples_per_scene = kSamples;
      o.image_width = 96;
      o.image_height = 54;
      o.seed = 11;
      o.sweeps = sweeps;
      fs::remove_all(o.out_dir);
      auto summary = GenerateDataset(o);
      if (!summary.ok()) {
        setup_error_ = summary.status().ToString();
        return;
      }
      auto db = Database::Load(o.out_dir, o.version);
      if (!db.ok()) {
        setup_error_ = db.status().ToString();
        return;
      }
      (sweeps ? swept_ : plain_) = std::move(db).value();
    }
  }
  static void TearDownTestSuite() {
    plain_.reset();
    swept_.reset();
    for (const char* name : {"plain", "sweeps"}) fs::remove_all(Dir(name));
  }
  void SetUp() override { ASSERT_TRUE(setup_error_.empty()) << setup_error_; }

  static std::string setup_error_;
  static std::unique_ptr<Database> plain_, swept_;
};
std::string SweepsTest::setup_error_;
std::unique_ptr<Database> SweepsTest::plain_, SweepsTest::swept_;

// A sample_data's channel, through calibrated_sensor and sensor (the load checked the links).
std::string Channel(const Database& db, const SampleData& sd) {
  const auto& t = db.tables();
  const auto& cs = t.calibrated_sensor[db.Find(nuscenes::Table::kCalibratedSensor, db.Str(sd.calibrated_sensor_token))];
  return std::string(t.sensor[db.Find(nuscenes::Table::kSensor, db.Str(cs.sensor_token))].channel);
}

TEST_F(SweepsTest, CheckerFindsNoProblem) {
  nuscenes::CheckSummary summary;
  const auto problems =
      nuscenes::CheckDataset(Dir("sweeps").string(), "v1.0-mini", nuscenes::ImageCheckOptions{}, &summary);
  for (const auto& p : problems) ADD_FAILURE() << p.ToString();
  EXPECT_TRUE(problems.empty());
  EXPECT_EQ(summary.samples, kScenes * kSamples);
  EXPECT_EQ(summary.key_frames, kScenes * kSamples * kChannels);
  EXPECT_EQ(summary.sweeps, 6 * ExpectedSweeps("CAM_FRONT") + ExpectedSweeps("LIDAR_TOP"));
}

TEST_F(SweepsTest, SweepsPerChannelAreNonKeyFramesWithFilesAndPoses) {
  const Database& db = *swept_;
  const auto& t = db.tables();
  std::map<std::string, int> sweeps;
  std::set<std::string> logfiles;
  for (const auto& log : t.log) logfiles.insert(std::string(log.logfile));
  for (const SampleData& sd : t.sample_data) {
    if (sd.is_key_frame) continue;
    const std::string channel = Channel(db, sd);
    ++sweeps[channel];
    const std::string name(sd.filename);
    // sweeps/<CHANNEL>/<logfile>__<CHANNEL>__<timestamp>.<ext>
    const std::string prefix = "sweeps/" + channel + "/";
    ASSERT_EQ(name.rfind(prefix, 0), 0u) << name;
    const size_t sep = name.find("__", prefix.size());
    ASSERT_NE(sep, std::string::npos) << name;
    EXPECT_TRUE(logfiles.count(name.substr(prefix.size(), sep - prefix.size()))) << name;
    const bool lidar = channel == nuscenes::kLidarChannel;
    EXPECT_EQ(name.substr(sep), "__" + channel + "__" + std::to_string(sd.timestamp) + (lidar ? ".pcd.bin" : ".jpg"));
    auto path = db.FilePath(sd);
    ASSERT_TRUE(path.ok()) << path.status();
    ASSERT_TRUE(fs::is_regular_file(*path)) << *path;
    if (lidar) {
      EXPECT_EQ(sd.fileformat, "pcd");
      EXPECT_GT(fs::file_size(*path), 20u * 200) << *path;  // a scan of a few hundred points at least
      EXPECT_EQ(fs::file_size(*path) % 20, 0u) << *path;    // 5 float32 per point
    } else {
      EXPECT_EQ(sd.fileformat, "jpg");
      const cv::Mat image = cv::imread(*path);
      ASSERT_FALSE(image.empty()) << *path;
      EXPECT_EQ(image.cols, 96);
      EXPECT_EQ(image.rows, 54);
      EXPECT_EQ(sd.width, 96);
      EXPECT_EQ(sd.height, 54);
    }
    // Its own ego pose at its own time, planar and yaw-only.
    const Row pose = db.Find(nuscenes::Table::kEgoPose, db.Str(sd.ego_pose_token));
    ASSERT_NE(pose, nuscenes::kNoRow);
    const auto& ep = t.ego_pose[pose];
    EXPECT_EQ(ep.timestamp, sd.timestamp);
    EXPECT_EQ(ep.translation[2], 0.0);
    EXPECT_EQ(ep.rotation[1], 0.0);
    EXPECT_EQ(ep.rotation[2], 0.0);
  }
  ASSERT_EQ(sweeps.size(), static_cast<size_t>(kChannels));
  for (const auto& [channel, n] : sweeps) EXPECT_EQ(n, ExpectedSweeps(channel)) << channel;
  // Every sample_data has an ego pose of its own.
  EXPECT_EQ(t.ego_pose.size(), t.sample_data.size());
}

TEST_F(SweepsTest, ChainsRunFromFirstToLastKeyFrameThroughTheSweeps) {
  const Database& db = *swept_;
  const auto& t = db.tables();
  for (Row scene = 0; scene < db.scene_count(); ++scene) {
    const std::vector<Row>& samples = db.SceneSamples(scene);
    ASSERT_EQ(samples.size(), static_cast<size_t>(kSamples));
    for (int c = 0; c < kChannels; ++c) {
      auto key_frame = [&](Row sample) {
        return c < nuscenes::kNumCameras ? db.Camera(sample, c).sample_data : &db.Lidar(sample);
      };
      const SampleData* sd = key_frame(samples.front());
      const std::string channel = Channel(db, *sd);
      const int per_interval = channel == nuscenes::kLidarChannel ? kLidarSweeps : kCameraSweeps;
      EXPECT_EQ(sd->prev, nuscenes::kEmptyToken) << channel;
      size_t key = 0;
      int since_key = 0;
      int64_t last_ts = -1;
      while (true) {
        EXPECT_GT(sd->timestamp, last_ts) << channel;
        last_ts = sd->timestamp;
        EXPECT_EQ(Channel(db, *sd), channel);
        if (sd->is_key_frame) {
          ASSERT_LT(key, samples.size()) << channel;
          EXPECT_EQ(sd, key_frame(samples[key])) << channel << ": key frame " << key << " out of order";
          if (key > 0) {
            EXPECT_EQ(since_key, per_interval) << channel << " before key frame " << key;
          }
          ++key;
          since_key = 0;
        } else {
          ++since_key;
          // A sweep belongs to the sample that follows it: the next key frame.
          ASSERT_LT(key, samples.size()) << channel << ": a sweep after the last key frame";
          EXPECT_EQ(db.Find(nuscenes::Table::kSample, db.Str(sd->sample_token)), samples[key]) << channel;
          const Row sample = samples[key];
          EXPECT_LT(sd->timestamp, db.sample(sample).timestamp) << channel;
        }
        if (sd->next == nuscenes::kEmptyToken) break;
        const Row next = db.Find(nuscenes::Table::kSampleData, db.Str(sd->next));
        ASSERT_NE(next, nuscenes::kNoRow);
        ASSERT_EQ(t.sample_data[next].prev, sd->token) << channel;
        sd = &t.sample_data[next];
      }
      EXPECT_EQ(key, samples.size()) << channel << ": the chain misses key frames";
      EXPECT_TRUE(sd->is_key_frame) << channel << ": the chain does not end at the last key frame";
      EXPECT_EQ(sd, key_frame(samples.back())) << channel;
    }
  }
}

// What a camera frame is, as plain values to compare between the worlds.
std::string Describe(const Database& db, const nuscenes::CameraFrame& f) {
  const auto& cs = *f.calibrated_sensor;
  const auto& ep = *f.ego_pose;
  std::ostringstream out;
  out.precision(17);
  out << f.channel << " " << db.Str(f.sample_data->token) << " " << f.sample_data->filename << " "
      << f.sample_data->timestamp << " " << f.sample_data->width << "x" << f.sample_data->height << " calib "
      << db.Str(cs.token);
  for (double v : cs.translation) out << " " << v;
  for (double v : cs.rotation) out << " " << v;
  for (double v : cs.camera_intrinsic) out << " " << v;
  out << " pose " << db.Str(ep.token) << " " << ep.timestamp;
  for (double v : ep.translation) out << " " << v;
  for (double v : ep.rotation) out << " " << v;
  return out.str();
}

TEST_F(SweepsTest, KeyFrameViewIsTheSameAsWithoutSweeps) {
  ASSERT_EQ(swept_->sample_count(), plain_->sample_count());
  for (Row s = 0; s < plain_->sample_count(); ++s) {
    const std::string token(plain_->Str(plain_->sample(s).token));
    const Row r = swept_->Find(nuscenes::Table::kSample, token);
    ASSERT_NE(r, nuscenes::kNoRow) << token;
    for (int c = 0; c < nuscenes::kNumCameras; ++c) {
      EXPECT_EQ(Describe(*swept_, swept_->Camera(r, c)), Describe(*plain_, plain_->Camera(s, c)));
    }
    EXPECT_EQ(swept_->Str(swept_->Lidar(r).token), plain_->Str(plain_->Lidar(s).token));
    const auto &a = plain_->LidarEgoPose(s), &b = swept_->LidarEgoPose(r);
    EXPECT_EQ(swept_->Str(b.token), plain_->Str(a.token));
    EXPECT_EQ(b.translation, a.translation);
    EXPECT_EQ(b.rotation, a.rotation);
    EXPECT_EQ(b.timestamp, a.timestamp);
  }
}

// The sweeps world is the plain world plus sweeps: every file of the plain world is there with
// the same bytes, but for the two tables that gain rows (and the manifest that counts them);
// in those, every plain row is there unchanged, but for the key frames' prev/next.
TEST_F(SweepsTest, WorldWithSweepsIsTheWorldWithoutPlusSweeps) {
  const fs::path plain = Dir("plain"), swept = Dir("sweeps");
  const std::set<std::string> growing = {"v1.0-mini/sample_data.json", "v1.0-mini/ego_pose.json",
                                         "synthetic_manifest.json"};
  size_t files = 0;
  for (const auto& e : fs::recursive_directory_iterator(plain)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), plain).string();
    ASSERT_TRUE(fs::exists(swept / rel)) << rel;
    if (growing.count(rel) == 0) {
      EXPECT_TRUE(ReadFile(e.path()) == ReadFile(swept / rel)) << rel << " differs";
      ++files;
    }
  }
  EXPECT_GT(files, static_cast<size_t>(kScenes * kSamples * kChannels));
  for (const char* table : {"sample_data", "ego_pose"}) {
    const Json a = Json::parse(ReadFile(plain / "v1.0-mini" / (std::string(table) + ".json")));
    const Json b = Json::parse(ReadFile(swept / "v1.0-mini" / (std::string(table) + ".json")));
    std::map<std::string, Json> rows;
    for (const Json& row : b) rows[row["token"]] = row;
    for (Json row : a) {
      ASSERT_TRUE(rows.count(row["token"])) << table << " " << row["token"];
      Json other = rows.at(row["token"]);
      if (std::string(table) == "sample_data") {
        for (const char* link : {"prev", "next"}) {
          // A link at the scene's ends stays ""; the others now lead to a sweep.
          EXPECT_EQ(row[link] == "", other[link] == "") << row["token"] << " " << link;
          if (row[link] != "") {
            EXPECT_NE(row[link], other[link]) << row["token"] << " " << link;
          }
          row.erase(link);
          other.erase(link);
        }
      }
      EXPECT_EQ(row, other) << table;
    }
    EXPECT_GT(b.size(), a.size()) << table;
  }
}

TEST_F(SweepsTest, LabelsAreTheSameAsWithoutSweeps) {
  std::vector<Row> scenes;
  for (Row s = 0; s < plain_->scene_count(); ++s) scenes.push_back(s);
  const auto windowed = nuscenes::SamplesWithFullWindow(*plain_, scenes);
  ASSERT_EQ(windowed.samples.size(), static_cast<size_t>(kScenes * (kSamples - 6)));
  int64_t vehicle_pixels = 0;
  for (Row s : windowed.samples) {
    const std::string token(plain_->Str(plain_->sample(s).token));
    const Row r = swept_->Find(nuscenes::Table::kSample, token);
    ASSERT_NE(r, nuscenes::kNoRow);
    auto wa = nuscenes::WindowOf(*plain_, s), wb = nuscenes::WindowOf(*swept_, r);
    ASSERT_TRUE(wa.ok() && wb.ok()) << token;
    const int present = static_cast<int>(wa->past.size()) - 1;
    auto a = labels::BuildLabels(labels::WindowFrames(*plain_, *wa), present, labels::LabelOptions{});
    auto b = labels::BuildLabels(labels::WindowFrames(*swept_, *wb), present, labels::LabelOptions{});
    ASSERT_TRUE(a.ok()) << a.status();
    ASSERT_TRUE(b.ok()) << b.status();
    auto same = [&token](const auto& x, const auto& y, const char* what) {
      ASSERT_EQ(x.shape, y.shape) << token << " " << what;
      ASSERT_EQ(x.values.size(), y.values.size()) << token << " " << what;
      for (size_t i = 0; i < x.values.size(); ++i) {
        ASSERT_EQ(x.values[i], y.values[i]) << token << " " << what << " element " << i;
      }
    };
    same(a->segmentation, b->segmentation, "segmentation");
    same(a->instance, b->instance, "instance");
    same(a->centerness, b->centerness, "centerness");
    same(a->offset, b->offset, "offset");
    same(a->flow, b->flow, "flow");
    for (uint8_t v : a->segmentation.values) vehicle_pixels += v;
  }
  EXPECT_GT(vehicle_pixels, 100) << "the labels compared carry vehicles";
}

// Real nuScenes has annotations without a lidar point (occluded or far objects), and objects
// that leave the annotated area and come back (a gap in the instance's chain): the generator
// writes both, the reader loads them, and the checker accepts them (CheckerFindsNoProblem).
TEST_F(SweepsTest, AnnotationsWithoutLidarPointsAndInstancesThatComeBackAreRead) {
  const Database& db = *swept_;
  const auto& t = db.tables();
  int zero = 0;
  for (Row s = 0; s < db.sample_count(); ++s) {
    for (Row a : db.SampleAnnotations(s)) zero += db.Annotation(a).annotation->num_lidar_pts == 0;
  }
  EXPECT_GT(zero, 0);
  int with_gap = 0;
  for (const auto& instance : t.instance) {
    int last = -1;
    bool gap = false;
    for (Row a = db.Find(nuscenes::Table::kSampleAnnotation, db.Str(instance.first_annotation_token));
         a != nuscenes::kNoRow; a = db.Find(nuscenes::Table::kSampleAnnotation, db.Str(t.sample_annotation[a].next))) {
      const int position =
          db.PositionInScene(db.Find(nuscenes::Table::kSample, db.Str(t.sample_annotation[a].sample_token)));
      gap |= last >= 0 && position > last + 1;
      last = position;
    }
    with_gap += gap;
  }
  EXPECT_GT(with_gap, 0) << "no instance leaves and comes back";
}

int RunTool(const std::string& args, const fs::path& out) {
  const std::string cmd = std::string(TBP_SYNTHETIC_TOOL) + " " + args + " > " + out.string() + " 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(GenerateCommandTest, SweepsFlagWritesSweepsThatCheckClean) {
  const fs::path dir = fs::temp_directory_path() / ("tbp_sweeps_tool_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path out = dir / "out.txt";
  for (const bool sweeps : {false, true}) {
    const fs::path root = dir / (sweeps ? "sweeps" : "plain");
    ASSERT_EQ(RunTool("generate --out " + root.string() + " --scenes 1 --samples-per-scene 3 --image-size 32x18" +
                          (sweeps ? " --sweeps" : ""),
                      out),
              0)
        << ReadFile(out);
    // 2 intervals: 6 cameras x 5 and 9 lidar sweeps each.
    const std::string counts =
        sweeps ? "21 key-frame and 78 sweep sample_data" : "21 key-frame and 0 sweep sample_data";
    EXPECT_EQ(sweeps, ReadFile(out).find(", 78 sweeps in") != std::string::npos) << ReadFile(out);
    ASSERT_EQ(RunTool("check --dataroot " + root.string(), out), 0) << ReadFile(out);
    EXPECT_NE(ReadFile(out).find("no problems (1 scenes, 3 samples, " + counts), std::string::npos) << ReadFile(out);
    EXPECT_EQ(fs::exists(root / "sweeps" / "CAM_FRONT"), sweeps);
  }
  fs::remove_all(dir);
}

// --camera-delays: the cameras of a sample fire 0 to 42 ms after its lidar, each with its own
// ego pose at its own time, as in nuScenes; the reader hands each camera its own pose, the
// checker accepts the world, and the lidar and the samples keep their timestamps.
TEST(CameraDelaysTest, EachCameraHasItsOwnTimeAndPose) {
  const fs::path dir = fs::temp_directory_path() / ("tbp_camera_delays_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  GeneratorOptions o;
  o.out_dir = dir.string();
  o.num_scenes = 1;
  o.samples_per_scene = 4;
  o.image_width = 64;
  o.image_height = 36;
  o.seed = 3;
  o.sweeps = true;
  o.camera_delays = true;
  ASSERT_TRUE(GenerateDataset(o).ok());
  const auto problems = nuscenes::CheckDataset(o.out_dir, o.version);
  EXPECT_TRUE(problems.empty()) << nuscenes::FormatProblems(problems, 20);
  auto db = Database::Load(o.out_dir, o.version);
  ASSERT_TRUE(db.ok()) << db.status();
  double largest_move = 0;       // between the lidar's pose and a camera's, metres
  int64_t front_left_delay = 0;  // the last camera clockwise
  for (Row s = 0; s < static_cast<Row>((*db)->tables().sample.size()); ++s) {
    const int64_t sample_ts = (*db)->sample(s).timestamp;
    const nuscenes::EgoPose& lidar = (*db)->LidarEgoPose(s);
    EXPECT_EQ(lidar.timestamp, sample_ts);
    int64_t previous_delay = -1;
    for (int c = 0; c < nuscenes::kNumCameras; ++c) {  // clockwise from CAM_FRONT, as the lidar turns
      const nuscenes::CameraFrame cam = (*db)->Camera(s, c);
      const int64_t delay = cam.sample_data->timestamp - sample_ts;
      EXPECT_GT(delay, previous_delay) << cam.channel;
      EXPECT_LT(delay, kLidarSpinUs) << cam.channel;
      if (c == 0) EXPECT_EQ(delay, 0);
      previous_delay = delay;
      front_left_delay = delay;
      EXPECT_EQ(cam.ego_pose->timestamp, cam.sample_data->timestamp) << cam.channel;
      const double dx = cam.ego_pose->translation[0] - lidar.translation[0];
      const double dy = cam.ego_pose->translation[1] - lidar.translation[1];
      largest_move = std::max(largest_move, std::hypot(dx, dy));
    }
  }
  EXPECT_GT(front_left_delay, 40000) << "CAM_FRONT_LEFT, 55 degrees short of a whole turn";
  EXPECT_EQ(CameraDelayUs(0.0), 0);
  EXPECT_EQ(CameraDelayUs(-M_PI / 2), 12500);  // a quarter turn clockwise
  EXPECT_EQ(CameraDelayUs(M_PI / 2), 37500);
  EXPECT_GT(largest_move, 0.05) << "the ego drives, so a camera 42 ms late sees from elsewhere";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tbp::synthetic
