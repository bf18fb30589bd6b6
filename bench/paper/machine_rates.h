// What this machine's arithmetic units give at the paper model's shapes, measured in this run:
// matrix multiplies (the system BLAS through LibTorch, and oneDNN through model/kernels/dense.h,
// each as one call over all rows and as chunks spread over the threads) and convolutions
// (LibTorch, which sends float convolutions to oneDNN).
#pragma once

#include <string>
#include <vector>

namespace tbp::bench {

struct MatmulShape {
  std::string name;
  int64_t rows, in, out;
};

struct MatmulRate {
  MatmulShape shape;
  double blas_whole = 0, blas_chunks = 0, onednn_whole = 0, onednn_chunks = 0;  // GFLOP/s
  double best() const;
};

// Each shape at `threads` threads; chunks of `chunk` rows (the fused PoseSync's inference_chunk,
// the most it puts in one chunk at the paper size).
std::vector<MatmulRate> MeasureMatmuls(const std::vector<MatmulShape>& shapes, int threads, int64_t chunk);

// The rate a workload with these shapes' FLOP runs at if each shape runs at its best:
// total FLOP / sum(FLOP_i / best_i).
double WeightedBest(const std::vector<MatmulRate>& rates);

struct ConvShape {
  std::string name;
  int64_t batch, in_channels, height, width, out_channels, kernel, stride;
};

// GFLOP/s of at::conv2d (padding kernel / 2) at `threads` threads.
double MeasureConv(const ConvShape& shape, int threads);

}  // namespace tbp::bench
