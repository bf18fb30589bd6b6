// The two training hot spots of the tiny PoseSync + STPT graph, forward + backward at the
// graph's sizes (configs/tbp_former_tiny.pbtxt), each against the way it used to run:
//   * SpatialCrossAttention samples, per camera, only the BEV queries that camera sees;
//     the dense form samples all 2500 and multiplies the misses by 0. Only the sampling
//     shrinks (to the third a camera sees); the projections of all queries and image tokens
//     stay, so the layer gains less than 3x (target: >= 1.2x).
//   * STPT with OpenBLAS on 1 thread (tbp's default, core/blas_threads.h) against 2 threads,
//     where OpenBLAS's pool competes with LibTorch's OpenMP threads (target: >= 1.2x).
//
//   build/bin/tbp_bench_training_hotspots     # times, both ratios, PASS/FAIL
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cstdio>
#include <map>
#include <string>

#include "core/blas_threads.h"
#include "model/posesync/spatial_cross_attention.h"
#include "plugins/temporal_stpt/stpt.h"

namespace tbp::bench {
namespace {

std::map<std::string, double> ms_per_iteration;

// Tiny PoseSync's first layer: 6 cameras, 50x50 queries of 32 channels, 2 image levels of a
// 128x256 image (16x32 and 8x16), 4 heads x 2 levels x 4 points, 4 pillar anchors. Each camera
// sees a third of the grid, as the surround rig does.
struct ScaInputs {
  model::SpatialShapes shapes = {{16, 32}, {8, 16}};
  torch::Tensor query, value, ref, mask;
  ScaInputs() {
    torch::manual_seed(0);
    query = torch::randn({1, 2500, 32}, torch::requires_grad());
    value = torch::randn({1, 6, 640, 32}, torch::requires_grad());
    ref = torch::rand({1, 6, 2500, 4, 2});
    mask = (torch::rand({1, 6, 2500, 1}) < 1.0 / 3).expand({1, 6, 2500, 4}).clone();
  }
};

model::SpatialCrossAttention MakeSca() {
  model::DeformableAttentionConfig c;
  c.embed_dims = 32;
  c.heads = 4;
  c.levels = 2;
  c.points = 4;
  c.dropout = 0;
  return model::SpatialCrossAttention(c, /*anchors=*/4);
}

// The dense form: every query sampled in every camera, misses zeroed by the hit mask.
torch::Tensor DenseSca(model::SpatialCrossAttentionImpl& sca, const ScaInputs& in) {
  const int64_t q = 2500;
  const torch::Tensor level_wh = torch::tensor({32.f, 16.f, 16.f, 8.f}).view({1, 1, 1, 2, 1, 1, 2});
  const torch::Tensor offsets = sca.sampling_offsets(in.query).view({1, q, 4, 2, 1, 4, 2}) / level_wh;
  const torch::Tensor weights =
      torch::softmax(sca.attention_weights(in.query).view({1, q, 4, 8}), -1).view({1, q, 4, 2, 4});
  const torch::Tensor values = sca.value_proj(in.value).view({1, 6, 640, 4, 8});
  const torch::Tensor hit = in.mask.any(-1).to(torch::kFloat);
  torch::Tensor slots = torch::zeros({1, q, 32});
  for (int64_t cam = 0; cam < 6; ++cam) {
    const torch::Tensor loc = (in.ref.select(1, cam).view({1, q, 1, 1, 1, 4, 2}) + offsets).view({1, q, 4, 2, 4, 2});
    slots = slots +
            model::MsDeformAttn(values.select(1, cam), in.shapes, {}, loc, weights) * hit.select(1, cam).unsqueeze(-1);
  }
  return in.query + sca.output_proj(slots / hit.sum(1).clamp_min(1.0).unsqueeze(-1));
}

void BM_SpatialCrossAttention(benchmark::State& state, bool rebatched, const char* label) {
  at::set_num_threads(2);
  ScaInputs in;
  model::SpatialCrossAttention sca = MakeSca();
  double total_ms = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const torch::Tensor out =
        rebatched ? sca->forward(in.query, in.value, in.shapes, in.ref, in.mask) : DenseSca(*sca, in);
    out.square().mean().backward();
    total_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  ms_per_iteration[label] = total_ms / state.iterations();
}

// The tiny STPT: C = 32 over a 50x50 grid, 3 past frames, 5 output times, map prior on.
void BM_StptForwardBackward(benchmark::State& state, int blas_threads, const char* label) {
  at::set_num_threads(2);
  if (!SetBlasThreads(blas_threads)) {
    state.SkipWithError("the BLAS in this process is not OpenBLAS");
    return;
  }
  model::TemporalShape shape;
  shape.bev_channels = shape.map_channels = shape.state_channels = 32;
  shape.past_frames = 3;
  shape.future_frames = 4;
  shape.rows = shape.cols = 50;
  torch::manual_seed(0);
  plugins::stpt::StptModel model(*plugins::stpt::StptConfigFromOptions(StptOptions(), shape));
  model->train();
  const torch::Tensor bev = torch::randn({1, 3, 32, 50, 50}), map = torch::randn({1, 32, 50, 50});
  double total_ms = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    model->forward(bev, map).square().mean().backward();
    total_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  ms_per_iteration[label] = total_ms / state.iterations();
  SetBlasThreads(1);
}

BENCHMARK_CAPTURE(BM_SpatialCrossAttention, rebatched, true, "sca_rebatched")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK_CAPTURE(BM_SpatialCrossAttention, dense, false, "sca_dense")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK_CAPTURE(BM_StptForwardBackward, blas_1_thread, 1, "stpt_blas1")->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK_CAPTURE(BM_StptForwardBackward, blas_2_threads, 2, "stpt_blas2")->Unit(benchmark::kMillisecond)->MinTime(3.0);

bool Report(const char* what, const char* slow, const char* fast, double target) {
  auto& m = ms_per_iteration;
  if (!m.count(slow) || !m.count(fast)) return true;  // filtered out
  const double ratio = m[slow] / m[fast];
  const bool pass = ratio >= target;
  std::printf("%s: %.1f ms against %.1f ms, %.2fx (target >= %.1fx: %s)\n", what, m[fast], m[slow], ratio, target,
              pass ? "PASS" : "FAIL");
  return pass;
}

}  // namespace
}  // namespace tbp::bench

int main(int argc, char** argv) {
  tbp::ApplyDefaultBlasThreads();  // as tbp runs; the STPT pair sets its own
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::printf("\n");
  const bool sca =
      tbp::bench::Report("SpatialCrossAttention fwd+bwd, rebatched vs dense", "sca_dense", "sca_rebatched", 1.2);
  const bool blas = tbp::bench::Report("STPT fwd+bwd, OpenBLAS 1 vs 2 threads", "stpt_blas2", "stpt_blas1", 1.2);
  return sca && blas ? 0 : 1;
}
