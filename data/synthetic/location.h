// Location: one nuScenes map location of the synthetic world and its road network.
//
// Contract: MakeLocation(i, rng) gives location i % 2: 0 = boston-seaport (right-hand traffic,
// vehicle n008, UTC-4), 1 = singapore-onenorth (left-hand traffic, vehicle n015, UTC+8), each
// with the real semantic-prior file name (maps/<md5>.png as the devkit's bitmap.py knows it)
// and its own grid (spacing and light phases drawn from rng). Every scene at a location shares
// its network, as real scenes share a map.
#pragma once

#include <memory>
#include <string>

#include "data/synthetic/rng.h"
#include "data/synthetic/road_network.h"

namespace tbp::synthetic {

struct Location {
  std::string name;
  std::string map_filename;  // relative to the dataroot
  std::string vehicle;       // log vehicle and logfile prefix
  int utc_offset_hours = 0;
  std::unique_ptr<RoadNetwork> net;
};

Location MakeLocation(int index, const Rng& rng);

}  // namespace tbp::synthetic
