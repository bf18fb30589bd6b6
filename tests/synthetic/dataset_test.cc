// End-to-end: generate small datasets and check what the devkit and our readers rely on.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "data/synthetic/generator.h"

namespace tbp::synthetic {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

const char* const kCameras[] = {"CAM_FRONT_LEFT", "CAM_FRONT", "CAM_FRONT_RIGHT",
                                "CAM_BACK_LEFT",  "CAM_BACK",  "CAM_BACK_RIGHT"};

std::string ReadFile(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

class DatasetTest : public ::testing::Test {
 protected:
  static fs::path Dir(const std::string& name) {
    return fs::temp_directory_path() / ("tbp_synth_" + std::to_string(::getpid()) + "_" + name);
  }
  static GeneratorOptions Options(const std::string& name, uint64_t seed) {
    GeneratorOptions o;
    o.out_dir = Dir(name).string();
    o.num_scenes = 3;
    o.samples_per_scene = 5;
    o.image_width = 192;
    o.image_height = 108;
    o.seed = seed;
    return o;
  }
  // Generated once for the suite. A failure is remembered and fails every test in SetUp:
  // an assertion inside SetUpTestSuite would only mark the tests skipped, which ctest passes.
  static void SetUpTestSuite() {
    setup_error_.clear();
    for (const auto& [name, seed] : {std::pair<const char*, uint64_t>{"a", 7}, {"b", 7}, {"c", 8}}) {
      auto s = GenerateDataset(Options(name, seed));
      if (!s.ok()) {
        setup_error_ = s.status().ToString();
      } else if (s->scenes != 3 || s->samples != 15) {
        setup_error_ = "generated " + std::to_string(s->scenes) + " scenes and " + std::to_string(s->samples) +
                       " samples, expected 3 and 15";
      }
      if (!setup_error_.empty()) return;
    }
  }
  void SetUp() override { ASSERT_TRUE(setup_error_.empty()) << setup_error_; }
  static std::string setup_error_;
  static void TearDownTestSuite() {
    for (const char* name : {"a", "b", "c"}) fs::remove_all(Dir(name));
  }
  static Json Table(const std::string& name) {
    return Json::parse(ReadFile(Dir("a") / "v1.0-mini" / (name + ".json")));
  }
  // Every file under `dir`, relative path -> bytes.
  static std::map<std::string, std::string> Files(const fs::path& dir) {
    std::map<std::string, std::string> out;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
      if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = ReadFile(e.path());
    }
    return out;
  }
};
std::string DatasetTest::setup_error_;

TEST_F(DatasetTest, SameSeedGivesByteIdenticalFilesOtherSeedDiffers) {
  const auto a = Files(Dir("a")), b = Files(Dir("b")), c = Files(Dir("c"));
  ASSERT_GT(a.size(), 100u);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [path, bytes] : a) {
    ASSERT_TRUE(b.count(path)) << path;
    EXPECT_TRUE(b.at(path) == bytes) << path << " differs between two runs with one seed";
  }
  EXPECT_NE(a.at("v1.0-mini/sample_annotation.json"), c.at("v1.0-mini/sample_annotation.json"));
  EXPECT_NE(a.at("v1.0-mini/ego_pose.json"), c.at("v1.0-mini/ego_pose.json"));
}

// The pinned outputs (tests/pinned) compare the generator version a world was made with.
TEST_F(DatasetTest, ManifestNamesTheGeneratorVersion) {
  const Json manifest = Json::parse(ReadFile(Dir("a") / "synthetic_manifest.json"));
  EXPECT_EQ(manifest.at("generator_version").get<int>(), kGeneratorVersion);
  EXPECT_EQ(manifest.at("seed").get<uint64_t>(), 7u);
}

TEST_F(DatasetTest, TablesHaveExactlyTheReferenceFields) {
  const std::map<std::string, std::set<std::string>> fields = {
      {"attribute", {"token", "name", "description"}},
      {"calibrated_sensor", {"token", "sensor_token", "translation", "rotation", "camera_intrinsic"}},
      {"category", {"token", "name", "description"}},
      {"ego_pose", {"token", "translation", "rotation", "timestamp"}},
      {"instance", {"token", "category_token", "nbr_annotations", "first_annotation_token", "last_annotation_token"}},
      {"log", {"token", "logfile", "vehicle", "date_captured", "location"}},
      {"map", {"token", "log_tokens", "category", "filename"}},
      {"sample", {"token", "timestamp", "scene_token", "next", "prev"}},
      {"sample_annotation",
       {"token", "sample_token", "instance_token", "attribute_tokens", "visibility_token", "translation", "size",
        "rotation", "num_lidar_pts", "num_radar_pts", "next", "prev"}},
      {"sample_data",
       {"token", "sample_token", "ego_pose_token", "calibrated_sensor_token", "filename", "fileformat", "width",
        "height", "timestamp", "is_key_frame", "next", "prev"}},
      {"scene",
       {"token", "name", "description", "log_token", "nbr_samples", "first_sample_token", "last_sample_token"}},
      {"sensor", {"token", "channel", "modality"}},
      {"visibility", {"token", "level", "description"}},
  };
  for (const auto& [table, want] : fields) {
    const Json t = Table(table);
    ASSERT_TRUE(t.is_array()) << table;
    ASSERT_FALSE(t.empty()) << table;
    std::set<std::string> tokens;
    for (const Json& rec : t) {
      std::set<std::string> got;
      for (const auto& [k, v] : rec.items()) got.insert(k);
      ASSERT_EQ(got, want) << table;
      const std::string tok = rec["token"];
      if (table != "visibility") {
        ASSERT_EQ(tok.size(), 32u) << table;
        ASSERT_EQ(tok.find_first_not_of("0123456789abcdef"), std::string::npos) << table << " " << tok;
      }
      ASSERT_TRUE(tokens.insert(tok).second) << table << " repeats token " << tok;
    }
  }
  EXPECT_EQ(Table("category").size(), 23u);
  EXPECT_EQ(Table("attribute").size(), 8u);
  EXPECT_EQ(Table("visibility").size(), 4u);
  EXPECT_EQ(Table("sensor").size(), 7u);
}

std::map<std::string, Json> Index(const Json& table) {
  std::map<std::string, Json> out;
  for (const Json& r : table) out[r["token"]] = r;
  return out;
}

double Norm4(const Json& q) {
  double s = 0;
  for (const auto& v : q) s += v.get<double>() * v.get<double>();
  return std::sqrt(s);
}

TEST_F(DatasetTest, ForeignKeysChainsTimestampsAndFiles) {
  const fs::path root = Dir("a");
  auto sensors = Index(Table("sensor")), calib = Index(Table("calibrated_sensor"));
  auto samples = Index(Table("sample")), sds = Index(Table("sample_data"));
  auto poses = Index(Table("ego_pose")), scenes = Index(Table("scene")), logs = Index(Table("log"));
  auto insts = Index(Table("instance")), anns = Index(Table("sample_annotation"));
  auto cats = Index(Table("category")), attrs = Index(Table("attribute")), vis = Index(Table("visibility"));

  // Maps cover every log and their files exist.
  std::set<std::string> mapped;
  for (const Json& m : Table("map")) {
    EXPECT_TRUE(fs::exists(root / m["filename"].get<std::string>())) << m["filename"];
    for (const auto& l : m["log_tokens"]) {
      EXPECT_TRUE(logs.count(l)) << l;
      mapped.insert(l);
    }
  }
  for (const auto& [tok, log] : logs) {
    EXPECT_TRUE(mapped.count(tok)) << "log not in any map: " << tok;
    EXPECT_TRUE(fs::exists(root / "maps" / "expansion" / (log["location"].get<std::string>() + ".json")));
  }
  for (const auto& [tok, c] : calib) {
    EXPECT_TRUE(sensors.count(c["sensor_token"]));
    EXPECT_NEAR(Norm4(c["rotation"]), 1.0, 1e-9);
  }

  // Scenes: sample chains agree with nbr_samples and first/last; timestamps increase.
  std::map<std::string, std::map<std::string, int>> channels_per_sample;
  for (const auto& [tok, sc] : scenes) {
    EXPECT_TRUE(logs.count(sc["log_token"]));
    std::string cur = sc["first_sample_token"];
    EXPECT_EQ(samples.at(cur)["prev"], "");
    int n = 0;
    int64_t last_ts = -1;
    std::string last;
    while (!cur.empty()) {
      const Json& s = samples.at(cur);
      EXPECT_EQ(s["scene_token"], tok);
      EXPECT_GT(s["timestamp"].get<int64_t>(), last_ts);
      last_ts = s["timestamp"];
      if (!s["next"].get<std::string>().empty()) EXPECT_EQ(samples.at(s["next"])["prev"], cur);
      last = cur;
      cur = s["next"];
      ++n;
    }
    EXPECT_EQ(n, sc["nbr_samples"].get<int>());
    EXPECT_EQ(last, sc["last_sample_token"]);
  }

  // Sample data: keys resolve, files exist with the recorded size, chains per channel.
  for (const auto& [tok, sd] : sds) {
    ASSERT_TRUE(samples.count(sd["sample_token"]));
    ASSERT_TRUE(poses.count(sd["ego_pose_token"]));
    ASSERT_TRUE(calib.count(sd["calibrated_sensor_token"]));
    const std::string channel = sensors.at(calib.at(sd["calibrated_sensor_token"])["sensor_token"])["channel"];
    ++channels_per_sample[sd["sample_token"]][channel];
    const fs::path file = root / sd["filename"].get<std::string>();
    ASSERT_TRUE(fs::exists(file)) << file;
    EXPECT_NE(sd["filename"].get<std::string>().find("samples/" + channel + "/"), std::string::npos);
    const Json& pose = poses.at(sd["ego_pose_token"]);
    EXPECT_EQ(pose["translation"][2].get<double>(), 0.0);
    EXPECT_NEAR(Norm4(pose["rotation"]), 1.0, 1e-9);
    EXPECT_EQ(pose["timestamp"], sd["timestamp"]);
    if (channel == "LIDAR_TOP") {
      EXPECT_EQ(sd["fileformat"], "pcd");
      const auto bytes = fs::file_size(file);
      EXPECT_GT(bytes, 20u * 200);  // a few hundred points at least
      EXPECT_EQ(bytes % 20, 0u);    // 5 float32 per point
    } else {
      EXPECT_EQ(sd["fileformat"], "jpg");
      const cv::Mat img = cv::imread(file.string());
      ASSERT_FALSE(img.empty()) << file;
      EXPECT_EQ(img.cols, sd["width"].get<int>());
      EXPECT_EQ(img.rows, sd["height"].get<int>());
    }
    for (const char* dir : {"prev", "next"}) {
      const std::string other = sd[dir];
      if (other.empty()) continue;
      const Json& o = sds.at(other);
      EXPECT_EQ(o[std::string(dir) == "prev" ? "next" : "prev"], tok);
      EXPECT_EQ(o["calibrated_sensor_token"], sd["calibrated_sensor_token"]);
      if (std::string(dir) == "next") EXPECT_GT(o["timestamp"].get<int64_t>(), sd["timestamp"].get<int64_t>());
    }
  }
  ASSERT_EQ(channels_per_sample.size(), samples.size());
  for (const auto& [s, ch] : channels_per_sample) {
    EXPECT_EQ(ch.size(), 7u) << s;
    for (const char* c : kCameras) EXPECT_EQ(ch.count(c) ? ch.at(c) : 0, 1) << s << " " << c;
    EXPECT_EQ(ch.count("LIDAR_TOP") ? ch.at("LIDAR_TOP") : 0, 1) << s;
  }

  // Instances and annotation chains.
  for (const auto& [tok, inst] : insts) {
    ASSERT_TRUE(cats.count(inst["category_token"]));
    std::string cur = inst["first_annotation_token"];
    EXPECT_EQ(anns.at(cur)["prev"], "");
    int n = 0;
    std::string last;
    int64_t last_ts = -1;
    while (!cur.empty()) {
      const Json& a = anns.at(cur);
      EXPECT_EQ(a["instance_token"], tok);
      const int64_t ts = samples.at(a["sample_token"])["timestamp"];
      EXPECT_GT(ts, last_ts);
      last_ts = ts;
      last = cur;
      cur = a["next"];
      ++n;
    }
    EXPECT_EQ(n, inst["nbr_annotations"].get<int>());
    EXPECT_EQ(last, inst["last_annotation_token"]);
  }
  for (const auto& [tok, a] : anns) {
    ASSERT_TRUE(samples.count(a["sample_token"]));
    ASSERT_TRUE(insts.count(a["instance_token"]));
    ASSERT_TRUE(vis.count(a["visibility_token"]));
    for (const auto& t : a["attribute_tokens"]) EXPECT_TRUE(attrs.count(t));
    EXPECT_NEAR(Norm4(a["rotation"]), 1.0, 1e-9);
    for (int k = 0; k < 3; ++k) EXPECT_GT(a["size"][k].get<double>(), 0.2);
    if (!a["next"].get<std::string>().empty()) {
      // Velocity-consistent tracks: no jump faster than 20 m/s between keyframes.
      const Json& n = anns.at(a["next"]);
      const double dt = (samples.at(n["sample_token"])["timestamp"].get<int64_t>() -
                         samples.at(a["sample_token"])["timestamp"].get<int64_t>()) /
                        1e6;
      const double dx = n["translation"][0].get<double>() - a["translation"][0].get<double>();
      const double dy = n["translation"][1].get<double>() - a["translation"][1].get<double>();
      EXPECT_LT(std::hypot(dx, dy) / dt, 20.0);
    }
  }
}

TEST_F(DatasetTest, WorldHasSignal) {
  const auto cats = Index(Table("category"));
  const auto insts = Index(Table("instance"));
  const auto attrs = Index(Table("attribute"));
  std::map<std::string, int> by_vis, by_attr, by_cat;
  int with_points = 0;
  for (const Json& a : Table("sample_annotation")) {
    ++by_vis[a["visibility_token"]];
    for (const auto& t : a["attribute_tokens"]) ++by_attr[attrs.at(t)["name"]];
    ++by_cat[cats.at(insts.at(a["instance_token"])["category_token"])["name"]];
    with_points += a["num_lidar_pts"].get<int>() > 0;
  }
  EXPECT_GT(by_cat["vehicle.car"], 20);
  EXPECT_GT(by_cat["human.pedestrian.adult"], 0);
  EXPECT_GT(by_vis["4"], 10);
  EXPECT_GT(by_vis["1"], 0);  // some objects are occluded
  EXPECT_GT(by_attr["vehicle.moving"], 0);
  EXPECT_GT(by_attr["vehicle.parked"], 0);
  EXPECT_GT(with_points, 10);
}

TEST_F(DatasetTest, SplitsListEverySceneOnce) {
  const Json splits = Json::parse(ReadFile(Dir("a") / "v1.0-mini" / "splits.json"));
  std::multiset<std::string> listed;
  for (const char* split : {"train", "val"}) {
    ASSERT_TRUE(splits.contains(split));
    for (const auto& s : splits[split]) listed.insert(s.get<std::string>());
  }
  EXPECT_GE(splits["val"].size(), 1u);
  const Json scenes = Table("scene");
  ASSERT_EQ(listed.size(), scenes.size());
  for (const Json& s : scenes) EXPECT_EQ(listed.count(s["name"].get<std::string>()), 1u) << s["name"];
}

TEST(GeneratorOptionsTest, BadOptionsNameTheOption) {
  GeneratorOptions o;
  o.out_dir = "/tmp/x";
  o.num_scenes = 0;
  EXPECT_NE(ValidateOptions(o).message().find("--scenes"), std::string::npos);
  int w = 0, h = 0;
  const Status s = ParseImageSize("400by225", "--image-size", &w, &h);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("--image-size"), std::string::npos);
  ASSERT_TRUE(ParseImageSize("400x225", "--image-size", &w, &h).ok());
  EXPECT_EQ(w, 400);
  EXPECT_EQ(h, 225);
}

}  // namespace
}  // namespace tbp::synthetic
