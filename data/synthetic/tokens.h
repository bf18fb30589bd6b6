// TokenFactory: nuScenes tokens (32 lowercase hex characters) derived from the seed.
//
// Contract: Make(kind, a, b, c) is a pure function of (seed, kind, a, b, c), so a record's
// token is known before the record is written (prev/next links are computed, not patched)
// and the same seed always yields the same tokens. Distinct inputs give distinct tokens with
// overwhelming probability (128 well-mixed bits); the table-integrity test checks uniqueness.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace tbp::synthetic {

class TokenFactory {
 public:
  explicit TokenFactory(uint64_t seed) : seed_(seed) {}
  std::string Make(std::string_view kind, uint64_t a = 0, uint64_t b = 0, uint64_t c = 0) const;

 private:
  uint64_t seed_;
};

}  // namespace tbp::synthetic
