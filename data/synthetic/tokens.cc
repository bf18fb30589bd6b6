#include "data/synthetic/tokens.h"

#include "data/synthetic/rng.h"

namespace tbp::synthetic {

std::string TokenFactory::Make(std::string_view kind, uint64_t a, uint64_t b, uint64_t c) const {
  uint64_t h = Mix64(seed_ ^ HashString(kind));
  h = Mix64(h ^ a);
  h = Mix64(h ^ (b * 0x9e3779b97f4a7c15ULL));
  h = Mix64(h ^ (c * 0xc2b2ae3d27d4eb4fULL));
  const uint64_t hi = h;
  const uint64_t lo = Mix64(h ^ 0x5bd1e9955bd1e995ULL);
  static const char kHex[] = "0123456789abcdef";
  std::string out(32, '0');
  for (int i = 0; i < 16; ++i) {
    out[i] = kHex[(hi >> (60 - 4 * i)) & 0xf];
    out[16 + i] = kHex[(lo >> (60 - 4 * i)) & 0xf];
  }
  return out;
}

}  // namespace tbp::synthetic
