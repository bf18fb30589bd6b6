// libFuzzer target: the nuScenes table loader and checker (data/nuscenes/checker.h). A small
// generated world is written once; each input replaces one of its tables (the first byte
// picks which) and the whole root is checked: any content must give problems, never a crash.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "data/nuscenes/checker.h"
#include "data/synthetic/generator.h"

namespace {

namespace fs = std::filesystem;

const char* kTables[] = {"attribute", "calibrated_sensor", "category",    "ego_pose", "instance", "log",       "map",
                         "sample",    "sample_annotation", "sample_data", "scene",    "sensor",   "visibility"};

struct World {
  std::string root;
  std::vector<std::string> names;             // the tables the world has
  std::map<std::string, std::string> tables;  // name -> original contents
};

World MakeWorld() {
  World w;
  w.root = (fs::temp_directory_path() / ("tbp_fuzz_tables_" + std::to_string(::getpid()))).string();
  tbp::synthetic::GeneratorOptions options;
  options.out_dir = w.root;
  options.num_scenes = 1;
  options.samples_per_scene = 3;
  options.image_width = 64;
  options.image_height = 36;
  if (!tbp::synthetic::GenerateDataset(options, nullptr).ok()) std::abort();
  for (const char* name : kTables) {
    const fs::path path = fs::path(w.root) / "v1.0-mini" / (std::string(name) + ".json");
    if (!fs::exists(path)) continue;
    w.names.push_back(name);
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    w.tables[name] = text.str();
  }
  return w;
}

void Write(const World& w, const std::string& table, const std::string& text) {
  std::ofstream(fs::path(w.root) / "v1.0-mini" / (table + ".json"), std::ios::trunc) << text;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const World world = MakeWorld();
  if (size == 0) return 0;
  const std::string& table = world.names[data[0] % world.names.size()];
  Write(world, table, std::string(reinterpret_cast<const char*>(data) + 1, size - 1));
  tbp::nuscenes::CheckDataset(world.root, "v1.0-mini");
  Write(world, table, world.tables.at(table));
  return 0;
}
