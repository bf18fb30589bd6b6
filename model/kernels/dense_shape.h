// The shape check both Dense implementations make before any work (dense.h, Errors).
#pragma once

#include <cstdint>
#include <sstream>
#include <stdexcept>

namespace tbp::kernels {

inline void CheckDenseShape(int64_t rows, int64_t in_features, int64_t in_stride, int64_t out_features,
                            int64_t out_stride) {
  if (in_features > 0 && out_features > 0 && in_stride >= in_features && out_stride >= out_features) return;
  std::ostringstream os;
  os << "Dense: bad shape: " << rows << " rows, " << in_features << " -> " << out_features << " features, strides "
     << in_stride << ", " << out_stride;
  throw std::invalid_argument(os.str());
}

}  // namespace tbp::kernels
