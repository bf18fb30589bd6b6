// Rng: the generator's only source of randomness.
//
// Contract: a thin wrapper over std::mt19937_64 whose draws are computed by our own formulas
// (not std::*_distribution, whose algorithms differ between standard libraries), so one seed
// gives the same world on every platform. Derive() gives an independent stream for a named
// sub-task (a location, a scene, an agent), so adding draws in one part of the world does not
// shift the draws of another.
#pragma once

#include <cstdint>
#include <random>
#include <string_view>
#include <vector>

namespace tbp::synthetic {

// SplitMix64 finaliser: a well-mixed 64-bit hash step.
uint64_t Mix64(uint64_t x);
// FNV-1a over the bytes of a string, for naming streams and token kinds.
uint64_t HashString(std::string_view s);

class Rng {
 public:
  explicit Rng(uint64_t seed) : seed_(seed), engine_(seed) {}

  // A new stream determined by this stream's seed and (name, index), independent of how many
  // values this stream has already drawn.
  Rng Derive(std::string_view name, uint64_t index = 0) const;

  double Uniform();                      // [0, 1)
  double Uniform(double lo, double hi);  // [lo, hi)
  int UniformInt(int lo, int hi);        // [lo, hi] inclusive
  bool Bernoulli(double p) { return Uniform() < p; }
  double Normal(double mean, double stddev);  // Box-Muller, no cached second value
  // Index drawn with probability proportional to weights (all >= 0, sum > 0).
  int Weighted(const std::vector<double>& weights);

 private:
  uint64_t seed_;
  std::mt19937_64 engine_;
};

}  // namespace tbp::synthetic
