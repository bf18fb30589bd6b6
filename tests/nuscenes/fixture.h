// A tiny, valid nuScenes-format root written by the tests themselves.
//
// Contract: MakeFixture() builds the 13 tables in memory (2 logs and maps, 2 scenes named
// scene-0061 and scene-0103 of `samples_per_scene` key frames, 6 cameras + LIDAR_TOP per
// sample with their own ego poses, 3 instances annotated across samples, 4 visibilities);
// tests may edit `tables` (nlohmann JSON arrays, keyed by table name) to seed a corruption,
// then Write(root) emits <root>/v1.0-mini/<table>.json, every referenced file (a few
// bytes each) and the map PNGs. The sample table of the second scene is written in
// reverse order so that readers must follow the next chain, not file order. Tokens are
// 32 hex characters; the handles below name the ones tests refer to. The fixture has no
// sweeps until AddSweep() inserts them.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tbp::nuscenes::testing {

inline constexpr const char* kVersion = "v1.0-mini";
inline const std::vector<std::string> kChannels = {"CAM_FRONT",     "CAM_FRONT_RIGHT", "CAM_BACK_RIGHT", "CAM_BACK",
                                                   "CAM_BACK_LEFT", "CAM_FRONT_LEFT",  "LIDAR_TOP"};

struct Fixture {
  std::map<std::string, nlohmann::json> tables;
  // Handles: scene_samples[s][k] is key frame k of scene s; key_frames[sample][c] is the
  // sample_data of kChannels[c] for that sample.
  std::vector<std::string> scenes;
  std::vector<std::vector<std::string>> scene_samples;
  std::map<std::string, std::vector<std::string>> key_frames;
  std::vector<std::string> logs, maps, instances;

  // Index of the record with `token` in `table` (the test fails loudly if absent: -1).
  int Find(const std::string& table, const std::string& token) const;
  nlohmann::json& Record(const std::string& table, const std::string& token);
  void Write(const std::string& root) const;

  // Inserts a sweep (is_key_frame false) of kChannels[channel] right after key frame `key` of
  // scene `scene` on that channel's chain, half way in time to the row that followed it, with
  // its own ego pose and a file under sweeps/; it belongs to the next sample, key + 1 (which
  // must exist). Returns its token.
  std::string AddSweep(int scene, int key, int channel);
};

Fixture MakeFixture(int samples_per_scene = 4);

// A fresh empty folder for one test: <TempDir>/tbp_nuscenes/<suite>.<test>.
std::string FreshDir();

// Reads a whole text file (empty string if missing).
std::string ReadFile(const std::string& path);

}  // namespace tbp::nuscenes::testing
