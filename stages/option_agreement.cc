// Options of two built-in nodes that must agree when one feeds the other, checked when a
// graph is built (core/graph_builder.h, RegisterGraphCheck). Each rule covers a mismatch that
// would run and be silently wrong, or fail every sample with a shape error far from its
// cause:
//   ImageDecodeNode height x width      = PoseSyncNode / LiftSplatNode image_height x image_width
//                                         (pillars are normalised by the image they project into)
//   BackboneNode out_channels           = PoseSyncNode embed_dims, LiftSplatNode in_channels
//   BackboneNode num_levels            >= PoseSyncNode levels
//   PoseSyncNode / LiftSplatNode grid   = TemporalModelNode grid (same cells, same metres)
//   TemporalBufferNode (WARP) grid      = TemporalModelNode grid
//   TemporalBufferNode frames           = TemporalModelNode past_frames (T+1)
//   PoseSyncNode embed_dims             = TemporalModelNode bev_channels, MapHeadNode in_channels
//   TemporalModelNode state_channels    = HeadsNode in_channels
// A rule applies to a pair when the second node is downstream of the first.
#include <cmath>
#include <functional>
#include <string>

#include "core/graph_builder.h"
#include "stages/backbone/backbone_options.pb.h"
#include "stages/heads/heads_options.pb.h"
#include "stages/image_decode/image_decode_options.pb.h"
#include "stages/lift_splat/lift_splat_options.pb.h"
#include "stages/posesync/posesync_options.pb.h"
#include "stages/temporal_buffer/temporal_buffer_options.pb.h"
#include "stages/temporal_model/temporal_model_options.pb.h"

namespace tbp::stages {
namespace {

template <typename Options>
const Options& OptionsOf(const BuiltNode& node) {
  if (const auto* typed = dynamic_cast<const Options*>(node.options.get())) return *typed;
  return Options::default_instance();
}

// What a rule says about one pair: empty when they agree, else "what A has, what B has".
template <typename Up, typename Down>
using Rule = std::function<std::string(const Up&, const Down&)>;

// Applies `rule` to every (up_type node, down_type node downstream of it) pair of the graph.
template <typename Up, typename Down>
void Check(const ValidatedGraph& graph, const char* up_type, const char* down_type, const Rule<Up, Down>& rule,
           std::string* problems) {
  for (int up = 0; up < static_cast<int>(graph.nodes.size()); ++up) {
    if (graph.nodes[up].type != up_type) continue;
    for (int down : DownstreamNodes(graph, up)) {
      if (graph.nodes[down].type != down_type) continue;
      const std::string mismatch = rule(OptionsOf<Up>(graph.nodes[up]), OptionsOf<Down>(graph.nodes[down]));
      if (mismatch.empty()) continue;
      *problems += StrCat() << (problems->empty() ? "" : "\n") << "nodes '" << graph.nodes[up].name << "' (" << up_type
                            << ") and '" << graph.nodes[down].name << "' (" << down_type << ") disagree: " << mismatch;
    }
  }
}

std::string GridText(const BevGridOptions& g) {
  return StrCat() << "x [" << g.x_min() << ", " << g.x_max() << "] y [" << g.y_min() << ", " << g.y_max() << "] at "
                  << g.resolution() << " m";
}

bool SameGrid(const BevGridOptions& a, const BevGridOptions& b) {
  auto near = [](double u, double v) { return std::abs(u - v) <= 1e-9 * std::max(1.0, std::abs(u)); };
  return near(a.x_min(), b.x_min()) && near(a.x_max(), b.x_max()) && near(a.y_min(), b.y_min()) &&
         near(a.y_max(), b.y_max()) && near(a.resolution(), b.resolution());
}

// "<a's field> a, <b's field> b" when a != b.
std::string Unequal(const char* a_field, int64_t a, const char* b_field, int64_t b) {
  if (a == b) return "";
  return StrCat() << a_field << " " << a << ", " << b_field << " " << b << " (they must be equal)";
}

std::string ImageSize(const char* encoder, int64_t decode_h, int64_t decode_w, int64_t h, int64_t w) {
  if (decode_h == h && decode_w == w) return "";
  return StrCat() << "the decoder writes " << decode_h << " x " << decode_w << " images (height x width), the "
                  << encoder << " projects into " << h << " x " << w
                  << " (image_height x image_width); set both to the same size";
}

std::string Grid(const char* what, const BevGridOptions& a, const BevGridOptions& b) {
  if (SameGrid(a, b)) return "";
  return StrCat() << what << " grid " << GridText(a) << ", temporal model grid " << GridText(b)
                  << " (they must be the same grid)";
}

Status CheckBuiltinAgreement(const ValidatedGraph& g) {
  std::string p;
  Check<ImageDecodeOptions, PoseSyncOptions>(
      g, "ImageDecodeNode", "PoseSyncNode",
      [](const auto& d, const auto& e) {
        return ImageSize("encoder", d.height(), d.width(), e.image_height(), e.image_width());
      },
      &p);
  Check<ImageDecodeOptions, LiftSplatOptions>(
      g, "ImageDecodeNode", "LiftSplatNode",
      [](const auto& d, const auto& e) {
        return ImageSize("lift-splat", d.height(), d.width(), e.image_height(), e.image_width());
      },
      &p);
  Check<BackboneOptions, PoseSyncOptions>(
      g, "BackboneNode", "PoseSyncNode",
      [](const auto& b, const auto& e) {
        std::string m = Unequal("out_channels", b.out_channels(), "embed_dims", e.embed_dims());
        if (m.empty() && b.num_levels() < e.levels()) {
          m = StrCat() << "num_levels " << b.num_levels() << " < levels " << e.levels()
                       << " (the encoder samples more feature levels than the backbone makes)";
        }
        return m;
      },
      &p);
  Check<BackboneOptions, LiftSplatOptions>(
      g, "BackboneNode", "LiftSplatNode",
      [](const auto& b, const auto& l) {
        return Unequal("out_channels", b.out_channels(), "in_channels", l.in_channels());
      },
      &p);
  Check<PoseSyncOptions, TemporalModelOptions>(
      g, "PoseSyncNode", "TemporalModelNode",
      [](const auto& e, const auto& t) {
        const std::string grid = Grid("encoder", e.grid(), t.grid());
        return grid.empty() ? Unequal("embed_dims", e.embed_dims(), "bev_channels", t.bev_channels()) : grid;
      },
      &p);
  Check<LiftSplatOptions, TemporalModelOptions>(
      g, "LiftSplatNode", "TemporalModelNode",
      [](const auto& l, const auto& t) { return Grid("lift-splat", l.grid(), t.grid()); }, &p);
  Check<TemporalBufferOptions, TemporalModelOptions>(
      g, "TemporalBufferNode", "TemporalModelNode",
      [](const auto& b, const auto& t) {
        const std::string frames = Unequal("frames", b.frames(), "past_frames", t.past_frames());
        if (!frames.empty() || b.mode() != TemporalBufferOptions::WARP) return frames;
        return Grid("buffer (WARP)", b.grid(), t.grid());
      },
      &p);
  Check<PoseSyncOptions, MapHeadOptions>(
      g, "PoseSyncNode", "MapHeadNode",
      [](const auto& e, const auto& m) {
        return Unequal("embed_dims", e.embed_dims(), "in_channels", m.in_channels());
      },
      &p);
  Check<TemporalModelOptions, HeadsOptions>(
      g, "TemporalModelNode", "HeadsNode",
      [](const auto& t, const auto& h) {
        return Unequal("state_channels", t.state_channels(), "in_channels", h.in_channels());
      },
      &p);
  if (p.empty()) return OkStatus();
  return InvalidArgumentError(p);
}

[[maybe_unused]] const bool registered = RegisterGraphCheck("built-in option agreement", CheckBuiltinAgreement);

}  // namespace
}  // namespace tbp::stages
