#include "data/synthetic/sweeps.h"

#include <cmath>

namespace tbp::synthetic {

std::vector<int64_t> SweepTimestamps(int64_t key_us, int64_t interval_us, int count, int64_t jitter_us, Rng& rng) {
  std::vector<int64_t> out;
  out.reserve(count);
  for (int j = 1; j <= count; ++j) {
    const int64_t nominal =
        key_us + static_cast<int64_t>(std::llround(static_cast<double>(interval_us) * j / (count + 1)));
    const int64_t jitter =
        jitter_us > 0 ? rng.UniformInt(static_cast<int>(-jitter_us), static_cast<int>(jitter_us)) : 0;
    out.push_back(nominal + jitter);
  }
  return out;
}

int64_t CameraDelayUs(double yaw) {
  const double turn = std::fmod(std::fmod(-yaw, 2 * M_PI) + 2 * M_PI, 2 * M_PI) / (2 * M_PI);
  return std::llround(turn * kLidarSpinUs) % kLidarSpinUs;  // a yaw of -0.0 or 2 pi is 0, not a turn
}

}  // namespace tbp::synthetic
