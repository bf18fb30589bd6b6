// Typed, memory-lean rows of the 13 nuScenes tables (docs/data.md).
//
// Contract: one struct per table, fields named as in the JSON. Tokens and foreign keys are
// TokenIds into Tables::tokens (kEmptyToken = the format's "" = "none"); free text lives in
// Tables::text. Vectors and quaternions are kept exactly as stored (rotation is
// [w, x, y, z]); convert them with pose.h, never by hand. Rows are in file order; a
// TableIndex (table_index.h) maps tokens to rows. Nothing here validates: parsing reports
// type problems (table_parsers.h), consistency is checked by consistency_checks.h.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>
#include <vector>

#include "data/nuscenes/string_pool.h"

namespace tbp::nuscenes {

using Vec3 = std::array<double, 3>;
using QuatWxyz = std::array<double, 4>;  // as stored: w, x, y, z
using Row = uint32_t;                    // index of a row in its table's vector
inline constexpr Row kNoRow = UINT32_MAX;

struct Attribute {
  TokenId token = kEmptyToken;
  std::string_view name, description;
};

struct CalibratedSensor {
  TokenId token = kEmptyToken;
  TokenId sensor_token = kEmptyToken;
  Vec3 translation{};                        // sensor origin in the ego body frame, metres
  QuatWxyz rotation{};                       // sensor -> ego
  bool has_intrinsic = false;                // false for the empty list [] that non-cameras carry
  std::array<double, 9> camera_intrinsic{};  // row-major 3x3
};

struct Category {
  TokenId token = kEmptyToken;
  std::string_view name, description;
  bool has_index = false;  // `index` is only required with lidarseg/panoptic
  int32_t index = -1;
};

struct EgoPose {
  TokenId token = kEmptyToken;
  Vec3 translation{};     // global frame
  QuatWxyz rotation{};    // ego -> global
  int64_t timestamp = 0;  // µs
};

struct Instance {
  TokenId token = kEmptyToken;
  TokenId category_token = kEmptyToken;
  int32_t nbr_annotations = 0;
  TokenId first_annotation_token = kEmptyToken;
  TokenId last_annotation_token = kEmptyToken;
};

struct Log {
  TokenId token = kEmptyToken;
  std::string_view logfile, vehicle, date_captured, location;
};

struct Map {
  TokenId token = kEmptyToken;
  bool has_log_tokens = false;  // the devkit rejects a map without the key ("teaser")
  std::vector<TokenId> log_tokens;
  std::string_view category, filename;
};

struct Sample {
  TokenId token = kEmptyToken;
  int64_t timestamp = 0;
  TokenId scene_token = kEmptyToken;
  TokenId prev = kEmptyToken, next = kEmptyToken;
};

struct SampleAnnotation {
  TokenId token = kEmptyToken;
  TokenId sample_token = kEmptyToken;
  TokenId instance_token = kEmptyToken;
  TokenId visibility_token = kEmptyToken;  // may be "" (not annotated)
  TokenId prev = kEmptyToken, next = kEmptyToken;
  std::vector<TokenId> attribute_tokens;
  Vec3 translation{};  // box centre, global frame
  Vec3 size{};         // width, length, height
  QuatWxyz rotation{};
  int32_t num_lidar_pts = 0, num_radar_pts = 0;
};

struct SampleData {
  TokenId token = kEmptyToken;
  TokenId sample_token = kEmptyToken;
  TokenId ego_pose_token = kEmptyToken;
  TokenId calibrated_sensor_token = kEmptyToken;
  TokenId prev = kEmptyToken, next = kEmptyToken;
  std::string_view filename;    // relative to the dataroot
  std::string_view fileformat;  // interned ("jpg", "pcd")
  int32_t width = 0, height = 0;
  int64_t timestamp = 0;
  bool is_key_frame = false;
};

struct Scene {
  TokenId token = kEmptyToken;
  std::string_view name, description;
  TokenId log_token = kEmptyToken;
  int32_t nbr_samples = 0;
  TokenId first_sample_token = kEmptyToken, last_sample_token = kEmptyToken;
};

struct Sensor {
  TokenId token = kEmptyToken;
  std::string_view channel, modality;
};

struct Visibility {
  TokenId token = kEmptyToken;
  std::string_view level, description;
};

// The 13 tables, in the order the devkit lists them.
enum class Table : int {
  kAttribute,
  kCalibratedSensor,
  kCategory,
  kEgoPose,
  kInstance,
  kLog,
  kMap,
  kSample,
  kSampleAnnotation,
  kSampleData,
  kScene,
  kSensor,
  kVisibility,
};
inline constexpr int kNumTables = 13;
// "sample_data" etc.: the JSON file stem and the name problems report.
const char* TableName(Table t);

struct Tables {
  StringPool tokens;  // tokens, foreign keys and interned small strings
  StringArena text;   // free text and filenames
  std::vector<Attribute> attribute;
  std::vector<CalibratedSensor> calibrated_sensor;
  std::vector<Category> category;
  std::vector<EgoPose> ego_pose;
  std::vector<Instance> instance;
  std::vector<Log> log;
  std::vector<Map> map;
  std::vector<Sample> sample;
  std::vector<SampleAnnotation> sample_annotation;
  std::vector<SampleData> sample_data;
  std::vector<Scene> scene;
  std::vector<Sensor> sensor;
  std::vector<Visibility> visibility;

  std::string_view Str(TokenId id) const { return tokens.Str(id); }
};

}  // namespace tbp::nuscenes
