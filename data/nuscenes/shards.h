// How a split is cut into shards for a distributed batch run: whole scenes (the temporal
// buffer needs a scene's samples in order, on one rank), balanced by sample count.
//
//   Assignment  longest-processing-time first: scenes by sample count, largest first (ties in
//               split order), each to the shard with the fewest samples so far (ties: the
//               lowest shard). Every rank computes the same assignment from the same split.
//   Order       within a shard the scenes keep their split order.
#pragma once

#include <cstdint>
#include <vector>

namespace tbp::nuscenes {

// The shard of each scene, given each scene's sample count, for `shards` >= 1 shards.
std::vector<int> AssignScenesToShards(const std::vector<int64_t>& samples_per_scene, int shards);

}  // namespace tbp::nuscenes
