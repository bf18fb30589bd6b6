#include "data/synthetic/location.h"

namespace tbp::synthetic {

Location MakeLocation(int index, const Rng& parent) {
  Rng rng = parent.Derive("location", index % 2);
  Location loc;
  RoadNetwork::Params p;
  if (index % 2 == 0) {
    loc.name = "boston-seaport";
    loc.map_filename = "maps/36092f0b03a857c6a3403e25b4b7aab3.png";
    loc.vehicle = "n008";
    loc.utc_offset_hours = -4;
    p.right_hand = true;
  } else {
    loc.name = "singapore-onenorth";
    loc.map_filename = "maps/53992ee3023e5494b90c316c183be829.png";
    loc.vehicle = "n015";
    loc.utc_offset_hours = 8;
    p.right_hand = false;
  }
  p.grid = 4;
  p.spacing = rng.Uniform(62.0, 80.0);
  p.margin = 40.0;
  for (int n = 0; n < p.grid * p.grid; ++n) {
    p.light_offsets.push_back(rng.Uniform(0.0, RoadNetwork::kLightCycle));
  }
  loc.net = std::make_unique<RoadNetwork>(p);
  return loc;
}

}  // namespace tbp::synthetic
