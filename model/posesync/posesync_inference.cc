#include "model/posesync/posesync_inference.h"

#include <algorithm>
#include <cstring>

#include "model/kernels/module_kernels.h"
#include "model/kernels/vector_kernels.h"
#include "model/posesync/posesync_encoder.h"

namespace tbp::model {
namespace {

using kernels::Activation;
using kernels::DenseWeights;
using kernels::ForEachItem;
using kernels::LayerNormWeights;

constexpr int64_t kQueue = 2;  // BevSelfAttention's [q, q] queue

struct LayerWeights {
  bool self_attention = false;
  std::unique_ptr<DenseWeights> sa_offsets, sa_weights, sa_value, sa_output;
  std::unique_ptr<LayerNormWeights> norm_sa;
  DenseWeights ca_offsets, ca_weights, ca_value, ca_output;
  LayerNormWeights norm_ca;
  DenseWeights ffn_in, ffn_out;
  LayerNormWeights norm_ffn;

  explicit LayerWeights(const PoseSyncLayerImpl& layer)
      : ca_offsets(*layer.cross_attn->sampling_offsets),
        ca_weights(*layer.cross_attn->attention_weights),
        ca_value(*layer.cross_attn->value_proj),
        ca_output(*layer.cross_attn->output_proj),
        norm_ca(*layer.norm_ca),
        ffn_in(*layer.ffn->ptr<torch::nn::LinearImpl>(0)),
        ffn_out(*layer.ffn->ptr<torch::nn::LinearImpl>(3)),
        norm_ffn(*layer.norm_ffn) {
    if (layer.self_attn) {
      self_attention = true;
      sa_offsets = std::make_unique<DenseWeights>(*layer.self_attn->sampling_offsets);
      sa_weights = std::make_unique<DenseWeights>(*layer.self_attn->attention_weights);
      sa_value = std::make_unique<DenseWeights>(*layer.self_attn->value_proj);
      sa_output = std::make_unique<DenseWeights>(*layer.self_attn->output_proj);
      norm_sa = std::make_unique<LayerNormWeights>(*layer.norm_sa);
    }
  }
};

// Sizes of one forward, from the encoder's config and the features.
struct Dims {
  int64_t c, heads, head_dim, levels, points, anchors, sa_points, ffn, rows, cols, queries, cameras, tokens;
  int64_t sa_offsets() const { return kQueue * heads * sa_points * 2; }
  int64_t sa_weights() const { return kQueue * heads * sa_points; }
  int64_t ca_offsets() const { return heads * levels * points * 2; }
  int64_t ca_weights() const { return heads * levels * points; }
  int64_t proj_width() const { return std::max(sa_offsets() + sa_weights(), ca_offsets() + ca_weights()); }
};

// One thread's buffers for one chunk of queries.
struct ChunkScratch {
  std::vector<float> joint, proj, sampled, a, b, hidden, loc;
  std::vector<float> hit_weights, hit_sampled;  // one camera's hit queries, compacted
  std::vector<int64_t> hit_rows;
  std::vector<int32_t> count;
};

// A workspace's buffers, named here so that the steps of Forward can take them (Workspace is
// the header's private pooled type).
struct ForwardBuffers {
  std::vector<float> state[2];    // the queries before and after a layer, [Q, C]
  std::vector<float> self_value;  // the self-attention's values, [Q, C]
  // The cross-attention's values head-major, [N, Hh, Nv, C / Hh]: one head of one camera is a
  // contiguous map small enough for L2, which the head's samples of a whole chunk then hit.
  std::vector<float> cam_value;
  std::vector<uint8_t> hit;           // [N, Q]: camera n sees query q (any anchor)
  std::vector<ChunkScratch> scratch;  // one per intra-op thread

  void Size(const Dims& d, int64_t chunk, int64_t workers) {
    for (auto& s : state) s.resize(d.queries * d.c);
    self_value.resize(d.queries * d.c);
    cam_value.resize(d.cameras * d.tokens * d.c);
    hit.resize(d.cameras * d.queries);
    scratch.resize(std::max<int64_t>(workers, static_cast<int64_t>(scratch.size())));
    for (auto& s : scratch) {
      s.joint.resize(chunk * 2 * d.c);
      s.proj.resize(chunk * d.proj_width());
      s.sampled.resize(chunk * d.c);
      s.a.resize(chunk * d.c);
      s.b.resize(chunk * d.c);
      s.hidden.resize(chunk * d.ffn);
      s.loc.resize(chunk * std::max(d.sa_offsets(), d.ca_offsets()));
      s.hit_weights.resize(chunk * d.ca_weights());
      s.hit_sampled.resize(chunk * d.c);
      s.hit_rows.resize(chunk);
      s.count.resize(chunk);
    }
  }
};

}  // namespace

struct PoseSyncInference::Workspace : ForwardBuffers {};

namespace {

// Everything one layer needs for one batch element.
struct LayerRun {
  const Dims& d;
  const LayerWeights& w;
  const PoseSyncEncoderImpl& encoder;
  const float* in;          // [Q, C]
  float* out;               // [Q, C]
  const float* self_value;  // [Q, C]
  const float* cam_value;   // [N, Hh, Nv, C / Hh]
  const uint8_t* hit;       // [N, Q]
  const float* ref_cam;     // [N, Q, D, 2]
  const SpatialShapes& shapes;
  const std::vector<int64_t>& level_start;

  // The self-attention (BevSelfAttention) of rows [q0, q0 + n) into s.a.
  void SelfAttention(int64_t q0, int64_t n, ChunkScratch& s) const {
    const int64_t c = d.c, half = c / 2, pw = d.proj_width();
    const float* row_embed = encoder.row_embed->weight.data_ptr<float>();
    const float* col_embed = encoder.col_embed->weight.data_ptr<float>();
    for (int64_t r = 0; r < n; ++r) {
      const int64_t q = q0 + r, i = q / d.cols, j = q % d.cols;
      const float* x = in + q * c;
      float* joint = s.joint.data() + r * 2 * c;
      std::memcpy(joint, x, c * sizeof(float));
      for (int64_t k = 0; k < half; ++k) joint[c + k] = x[k] + row_embed[i * half + k];
      for (int64_t k = half; k < c; ++k) joint[c + k] = x[k] + col_embed[j * half + (k - half)];
    }
    float* proj = s.proj.data();
    w.sa_offsets->Apply(s.joint.data(), n, 2 * c, proj, pw);
    w.sa_weights->Apply(s.joint.data(), n, 2 * c, proj + d.sa_offsets(), pw);
    const int64_t sa_points = kQueue * d.sa_points;
    const float cols = static_cast<float>(d.cols), rows = static_cast<float>(d.rows);
    const float inv_cols = 1.0f / cols, inv_rows = 1.0f / rows;
    for (int64_t r = 0; r < n; ++r) {
      float* pr = proj + r * pw;
      kernels::SoftmaxGroups(pr + d.sa_offsets(), d.heads * kQueue, d.sa_points, 1.0f / kQueue);
      const int64_t q = q0 + r;
      const float ref_u = (static_cast<float>(q % d.cols) + 0.5f) / cols;
      const float ref_v = (static_cast<float>(q / d.cols) + 0.5f) / rows;
      float* loc = s.loc.data() + r * d.sa_offsets();
      for (int64_t k = 0; k < d.heads * sa_points; ++k) {
        loc[2 * k] = ref_u + pr[2 * k] * inv_cols;
        loc[2 * k + 1] = ref_v + pr[2 * k + 1] * inv_rows;
      }
    }
    std::fill(s.sampled.begin(), s.sampled.begin() + n * c, 0.0f);
    const kernels::SampleLevel bev{self_value, d.rows, d.cols};
    kernels::DeformableSample(&bev, 1, d.heads, sa_points, d.head_dim, c, n, s.loc.data(), d.sa_offsets(),
                              proj + d.sa_offsets(), pw, s.sampled.data(), c);
    std::memcpy(s.a.data(), in + q0 * c, n * c * sizeof(float));
    w.sa_output->Apply(s.sampled.data(), n, c, s.a.data(), c, Activation::kNone, /*accumulate=*/true);
    w.norm_sa->Apply(s.a.data(), n);
  }

  // The spatial cross-attention of s.a (rows [q0, q0 + n)) into s.b.
  void CrossAttention(int64_t q0, int64_t n, ChunkScratch& s) const {
    const int64_t c = d.c, pw = d.proj_width(), lp = d.levels * d.points;
    float* proj = s.proj.data();
    w.ca_offsets.Apply(s.a.data(), n, c, proj, pw);
    w.ca_weights.Apply(s.a.data(), n, c, proj + d.ca_offsets(), pw);
    for (int64_t r = 0; r < n; ++r) kernels::SoftmaxGroups(proj + r * pw + d.ca_offsets(), d.heads, lp, 1.0f);
    std::fill(s.sampled.begin(), s.sampled.begin() + n * c, 0.0f);
    std::fill(s.count.begin(), s.count.begin() + n, 0);
    const int64_t hlp = d.ca_weights();
    std::vector<kernels::SampleLevel> levels(d.levels);
    std::vector<float> inv_level_w(d.levels), inv_level_h(d.levels);  // offsets are in pixels of their level
    for (int64_t l = 0; l < d.levels; ++l) {
      inv_level_w[l] = 1.0f / static_cast<float>(shapes[l].second);
      inv_level_h[l] = 1.0f / static_cast<float>(shapes[l].first);
    }
    for (int64_t cam = 0; cam < d.cameras; ++cam) {
      // The chunk's queries this camera sees, their locations and weights compacted.
      const uint8_t* seen = hit + cam * d.queries + q0;
      int64_t hits = 0;
      for (int64_t r = 0; r < n; ++r) {
        if (!seen[r]) continue;
        const float* ref = ref_cam + ((cam * d.queries) + q0 + r) * d.anchors * 2;
        const float* off = proj + r * pw;
        float* loc = s.loc.data() + hits * 2 * hlp;
        for (int64_t h = 0; h < d.heads; ++h) {
          for (int64_t l = 0; l < d.levels; ++l) {
            const float inv_w = inv_level_w[l], inv_h = inv_level_h[l];
            for (int64_t p = 0; p < d.points; ++p) {
              const int64_t i = (h * d.levels + l) * d.points + p, k = p % d.anchors;
              loc[2 * i] = ref[2 * k] + off[2 * i] * inv_w;
              loc[2 * i + 1] = ref[2 * k + 1] + off[2 * i + 1] * inv_h;
            }
          }
        }
        std::memcpy(s.hit_weights.data() + hits * hlp, off + d.ca_offsets(), hlp * sizeof(float));
        s.hit_rows[hits++] = r;
        ++s.count[r];
      }
      if (hits == 0) continue;
      std::fill(s.hit_sampled.begin(), s.hit_sampled.begin() + hits * c, 0.0f);
      for (int64_t h = 0; h < d.heads; ++h) {
        const float* head_map = cam_value + (cam * d.heads + h) * d.tokens * d.head_dim;
        for (int64_t l = 0; l < d.levels; ++l) {
          levels[l] = {head_map + level_start[l] * d.head_dim, shapes[l].first, shapes[l].second};
        }
        const int64_t first = h * d.levels * d.points;
        kernels::DeformableSample(levels.data(), d.levels, 1, d.points, d.head_dim, d.head_dim, hits,
                                  s.loc.data() + 2 * first, 2 * hlp, s.hit_weights.data() + first, hlp,
                                  s.hit_sampled.data() + h * d.head_dim, c);
      }
      for (int64_t k = 0; k < hits; ++k) {
        float* slot = s.sampled.data() + s.hit_rows[k] * c;
        const float* add = s.hit_sampled.data() + k * c;
        for (int64_t j = 0; j < c; ++j) slot[j] += add[j];
      }
    }
    for (int64_t r = 0; r < n; ++r) {
      const float inv_count = 1.0f / static_cast<float>(std::max(1, s.count[r]));
      float* slot = s.sampled.data() + r * c;
      for (int64_t k = 0; k < c; ++k) slot[k] *= inv_count;
    }
    std::memcpy(s.b.data(), s.a.data(), n * c * sizeof(float));
    w.ca_output.Apply(s.sampled.data(), n, c, s.b.data(), c, Activation::kNone, /*accumulate=*/true);
    w.norm_ca.Apply(s.b.data(), n);
  }

  // The feed-forward block of s.b into the layer's output rows.
  void FeedForward(int64_t q0, int64_t n, ChunkScratch& s) const {
    const int64_t c = d.c;
    w.ffn_in.Apply(s.b.data(), n, c, s.hidden.data(), d.ffn, Activation::kRelu);
    float* y = out + q0 * c;
    std::memcpy(y, s.b.data(), n * c * sizeof(float));
    w.ffn_out.Apply(s.hidden.data(), n, d.ffn, y, c, Activation::kNone, /*accumulate=*/true);
    w.norm_ffn.Apply(y, n);
  }

  void Chunk(int64_t q0, int64_t n, ChunkScratch& s) const {
    if (w.self_attention) {
      SelfAttention(q0, n, s);
    } else {
      std::memcpy(s.a.data(), in + q0 * d.c, n * d.c * sizeof(float));
    }
    CrossAttention(q0, n, s);
    FeedForward(q0, n, s);
  }
};

Dims ForwardDims(const PoseSyncEncoderConfig& config, int64_t tokens) {
  Dims d{};
  d.c = config.cross.embed_dims;
  d.heads = config.cross.heads;
  d.head_dim = d.c / d.heads;
  d.levels = config.cross.levels;
  d.points = config.cross.points;
  d.anchors = config.anchors;
  d.sa_points = config.self_attention_points;
  d.ffn = config.ffn_dims;
  d.rows = config.rows;
  d.cols = config.cols;
  d.queries = d.rows * d.cols;
  d.cameras = config.cameras;
  d.tokens = tokens;
  return d;
}

void CheckForwardInputs(const Dims& d, const at::Tensor& value, const torch::Tensor& ref_cam,
                        const torch::Tensor& mask) {
  const int64_t b = value.size(0);
  TORCH_CHECK(ref_cam.sizes() == torch::IntArrayRef({b, d.cameras, d.queries, d.anchors, 2}) &&
                  ref_cam.scalar_type() == at::kFloat,
              "PoseSyncInference: ref_cam must be float32 [", b, ", ", d.cameras, ", ", d.queries, ", ", d.anchors,
              ", 2], got ", ref_cam.scalar_type(), " ", ref_cam.sizes());
  TORCH_CHECK(value.scalar_type() == at::kFloat && value.is_cpu(), "PoseSyncInference: float32 CPU features only, got ",
              value.scalar_type(), " on ", value.device());
  TORCH_CHECK(mask.sizes() == torch::IntArrayRef({b, d.cameras, d.queries, d.anchors}),
              "PoseSyncInference: mask must be [B, N, Q, D], got ", mask.sizes());
  // The loops read host memory; GPU tensors take the module's forward (posesync_encoder.cc).
  TORCH_CHECK(ref_cam.is_cpu() && mask.is_cpu(), "PoseSyncInference: CPU tensors only, got ref_cam on ",
              ref_cam.device(), " and mask on ", mask.device());
}

// Where each level's tokens start in a camera's value map.
std::vector<int64_t> LevelStarts(const SpatialShapes& shapes, int64_t levels) {
  std::vector<int64_t> level_start;
  for (int64_t l = 0, start = 0; l < levels; ++l) {
    level_start.push_back(start);
    start += shapes[l].first * shapes[l].second;
  }
  return level_start;
}

// What every layer of every sample of one Forward shares.
struct ForwardPlan {
  const Dims& d;
  const PoseSyncEncoderImpl& encoder;
  const std::vector<LayerWeights>& layers;
  const SpatialShapes& shapes;
  const std::vector<int64_t>& level_start;
  int64_t workers;
  int64_t chunk;         // queries (or value tokens) per work item
  int64_t chunks;        // query chunks
  int64_t token_chunks;  // chunks of all cameras' value tokens
};

// A layer's full-grid step: the cross-attention's values of every camera (head-major into
// cam_value) and, with self-attention, the self-attention's values of every query.
void ProjectLayerValues(const ForwardPlan& p, const LayerWeights& w, const float* tokens, const float* in,
                        ForwardBuffers& ws) {
  const Dims& d = p.d;
  ForEachItem(p.token_chunks + (w.self_attention ? p.chunks : 0), p.workers, [&](int64_t item, int64_t worker) {
    if (item < p.token_chunks) {
      // Projected into the worker's scratch, then scattered head-major.
      const int64_t r0 = item * p.chunk, n = std::min(p.chunk, d.cameras * d.tokens - r0);
      float* projected = ws.scratch[worker].sampled.data();
      w.ca_value.Apply(tokens + r0 * d.c, n, d.c, projected, d.c);
      for (int64_t k = 0; k < n; ++k) {
        const int64_t cam = (r0 + k) / d.tokens, token = (r0 + k) % d.tokens;
        for (int64_t h = 0; h < d.heads; ++h) {
          std::memcpy(ws.cam_value.data() + ((cam * d.heads + h) * d.tokens + token) * d.head_dim,
                      projected + k * d.c + h * d.head_dim, d.head_dim * sizeof(float));
        }
      }
    } else {
      const int64_t q0 = (item - p.token_chunks) * p.chunk, n = std::min(p.chunk, d.queries - q0);
      w.sa_value->Apply(in + q0 * d.c, n, d.c, ws.self_value.data() + q0 * d.c, d.c);
    }
  });
}

// One sample through every layer: hits [N, Q], queries [Q, C], tokens [N, Nv, C], ref_cam
// [N, Q, D, 2]. Returns the state buffer that holds the result, [Q, C].
std::vector<float>& EncodeSample(const ForwardPlan& p, const uint8_t* hits, const float* queries, const float* tokens,
                                 const float* ref_cam, ForwardBuffers& ws) {
  const Dims& d = p.d;
  std::memcpy(ws.hit.data(), hits, ws.hit.size());
  std::memcpy(ws.state[0].data(), queries, ws.state[0].size() * sizeof(float));
  int cur = 0;
  for (const LayerWeights& w : p.layers) {
    const float* in = ws.state[cur].data();
    ProjectLayerValues(p, w, tokens, in, ws);
    const LayerRun run{d,
                       w,
                       p.encoder,
                       in,
                       ws.state[1 - cur].data(),
                       ws.self_value.data(),
                       ws.cam_value.data(),
                       ws.hit.data(),
                       ref_cam,
                       p.shapes,
                       p.level_start};
    ForEachItem(p.chunks, p.workers, [&](int64_t item, int64_t worker) {
      const int64_t q0 = item * p.chunk;
      run.Chunk(q0, std::min(p.chunk, d.queries - q0), ws.scratch[worker]);
    });
    cur = 1 - cur;
  }
  return ws.state[cur];
}

}  // namespace

PoseSyncInference::PoseSyncInference(const PoseSyncEncoderImpl& encoder, int64_t chunk)
    : encoder_(encoder), chunk_(chunk) {
  TORCH_CHECK(chunk > 0, "PoseSyncInference: chunk must be positive, got ", chunk);
}

PoseSyncInference::~PoseSyncInference() = default;

std::unique_ptr<PoseSyncInference::Workspace> PoseSyncInference::Acquire() const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (idle_.empty()) return std::make_unique<Workspace>();
  std::unique_ptr<Workspace> w = std::move(idle_.back());
  idle_.pop_back();
  return w;
}

void PoseSyncInference::Release(std::unique_ptr<Workspace> workspace) const {
  std::lock_guard<std::mutex> lock(mutex_);
  idle_.push_back(std::move(workspace));
}

torch::Tensor PoseSyncInference::Forward(const std::vector<torch::Tensor>& feats, const torch::Tensor& ref_cam,
                                         const torch::Tensor& mask) const {
  const std::pair<torch::Tensor, SpatialShapes> tokens_and_shapes = encoder_.ValueTokens(feats);
  const at::Tensor& value = tokens_and_shapes.first;  // [B, N, Nv, C]
  const SpatialShapes& shapes = tokens_and_shapes.second;
  const int64_t b = value.size(0);
  const Dims d = ForwardDims(encoder_.config(), value.size(2));
  CheckForwardInputs(d, value, ref_cam, mask);
  const std::vector<int64_t> level_start = LevelStarts(shapes, d.levels);
  std::vector<LayerWeights> layers;
  for (const auto& layer : *encoder_.layers) layers.emplace_back(*layer->as<PoseSyncLayerImpl>());

  const int64_t workers = std::max(1, at::get_num_threads());
  std::unique_ptr<Workspace> ws = Acquire();
  ws->Size(d, chunk_, workers);  // sized for the largest chunk
  const at::Tensor refs = ref_cam.contiguous();
  const at::Tensor hits = mask.any(-1).to(at::kByte).contiguous();  // [B, N, Q]
  const at::Tensor queries = encoder_.bev_queries->weight.contiguous();
  at::Tensor bev = at::empty({b, d.c, d.rows, d.cols}, value.options());
  // At least four chunks per thread, so that the dynamic hand-out balances them.
  const int64_t chunk = std::max<int64_t>(1, std::min(chunk_, (d.queries + 4 * workers - 1) / (4 * workers)));
  const ForwardPlan plan{d,
                         encoder_,
                         layers,
                         shapes,
                         level_start,
                         workers,
                         chunk,
                         (d.queries + chunk - 1) / chunk,
                         (d.cameras * d.tokens + chunk - 1) / chunk};
  for (int64_t bi = 0; bi < b; ++bi) {
    std::vector<float>& state = EncodeSample(plan, hits[bi].data_ptr<uint8_t>(), queries.data_ptr<float>(),
                                             value[bi].data_ptr<float>(), refs[bi].data_ptr<float>(), *ws);
    const at::Tensor result = at::from_blob(state.data(), {d.queries, d.c}, value.options());
    bev[bi].view({d.c, d.queries}).copy_(result.t());
  }
  Release(std::move(ws));
  return bev;
}

}  // namespace tbp::model
