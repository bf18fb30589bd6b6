// The trainer tests' scratch space: a folder per test and process (ctest runs suites side by
// side), and a generated world of 256x144 renders for a fixture's whole suite.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <string>

#include "data/synthetic/generator.h"

namespace tbp::train {

inline std::string ScratchDir(const std::string& name) {
  return ::testing::TempDir() + "/" + name + "_" + std::to_string(::getpid());
}

// `scenes` x `samples_per_scene` samples in `dir` (replacing what is there); the last scene is
// the generator's validation scene.
inline void GenerateTestWorld(const std::string& dir, int scenes, int samples_per_scene, int64_t seed) {
  std::filesystem::remove_all(dir);
  synthetic::GeneratorOptions o;
  o.out_dir = dir;
  o.num_scenes = scenes;
  o.samples_per_scene = samples_per_scene;
  o.image_width = 256;
  o.image_height = 144;
  o.seed = seed;
  ASSERT_TRUE(synthetic::GenerateDataset(o).ok());
}

}  // namespace tbp::train
