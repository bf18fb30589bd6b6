// The training run's random streams (trainer.h "Order"): the epoch's sample order, each
// visit's augmentation and LibTorch's generator at each step, all drawn from (seed, ...) alone.
// One unit so that every derivation a resumed run must repeat exactly is in one place.
#pragma once

#include <cstdint>

namespace tbp::train {

// splitmix64: independent streams from (seed, a, b) without correlated std::mt19937 seeds.
inline uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b = 0) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ull * (a + 1) + 0xBF58476D1CE4E5B9ull * (b + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Seeds the std::mt19937_64 that shuffles epoch `epoch`'s order.
inline uint64_t EpochOrderSeed(int64_t seed, int epoch) {
  return MixSeed(static_cast<uint64_t>(seed), static_cast<uint64_t>(epoch), 17);
}

// The augmentation seed of the sample at `position` of epoch `epoch`'s order.
inline uint64_t AugmentationSeed(int64_t seed, int epoch, int64_t position) {
  return MixSeed(static_cast<uint64_t>(seed), static_cast<uint64_t>(epoch), static_cast<uint64_t>(position));
}

// LibTorch's seed before step `step` on `rank`: rank 0 draws what it drew before ranks
// existed, the others draw their own streams.
inline uint64_t StepSeed(int64_t seed, int64_t step, int rank) {
  return MixSeed(static_cast<uint64_t>(seed), static_cast<uint64_t>(step), 3 + 7 * rank) >> 1;
}

}  // namespace tbp::train
