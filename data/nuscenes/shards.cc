#include "data/nuscenes/shards.h"

#include <algorithm>
#include <numeric>

namespace tbp::nuscenes {

std::vector<int> AssignScenesToShards(const std::vector<int64_t>& samples_per_scene, int shards) {
  std::vector<int> shard_of(samples_per_scene.size(), 0);
  if (shards <= 1) return shard_of;
  std::vector<size_t> by_size(samples_per_scene.size());
  std::iota(by_size.begin(), by_size.end(), 0);
  std::stable_sort(by_size.begin(), by_size.end(),
                   [&](size_t a, size_t b) { return samples_per_scene[a] > samples_per_scene[b]; });
  std::vector<int64_t> load(shards, 0);
  for (size_t scene : by_size) {
    const int lightest = static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
    shard_of[scene] = lightest;
    load[lightest] += samples_per_scene[scene];
  }
  return shard_of;
}

}  // namespace tbp::nuscenes
