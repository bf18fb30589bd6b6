// Instance post-processing: the heads' per-frame outputs -> instance ids that are consistent
// over the present and future frames, FIERY's procedure to the letter (docs/evaluation.md;
// `get_instance_segmentation_and_centers` and `make_instance_id_temporally_consistent` in
// wayveai/fiery fiery/utils/instance.py). Plain LibTorch + loops, no graph; the node is
// stages/postprocess/postprocess_node.h.
//
// Conventions (as the labels, data/labels/instance_targets.h): tensors are [.., X, Y] with
// X = rows (forward x) and Y = columns (left y); offset and flow are in pixels, channel 0 =
// row displacement, channel 1 = column displacement. Segmentation channel 1 is the vehicle.
// Floating inputs of any dtype are read as float32, the dtype FIERY's heads produce, so the
// strict thresholds compare in float32 (0.1f itself is dropped).
//
// Quirks of FIERY kept on purpose (protocol parity; each one has a test in
// tests/postprocess/):
//  * Centres ignore the foreground mask; a centre none of whose voters is foreground
//    disappears in the relabelling, and ids follow centre raster order.
//  * More than max_centres centres: the FIRST ones in raster order are kept, not the highest.
//  * Plateaus: equal neighbouring maxima all survive the NMS.
//  * Relabelling maps the sorted unique values to 0..K, so when no pixel is background the
//    smallest id becomes 0 (an instance is lost).
//  * Temporal matching: P = the sorted unique ids of the previous consistent frame minus the
//    FIRST one (FIERY assumes it is the background 0; if the frame has no background its
//    smallest id is silently dropped from matching).
//  * An empty previous frame (or an empty next frame) copies the next raw frame verbatim:
//    its ids 1..K are not renumbered and `largest` is not advanced, so ids may repeat ids of
//    earlier frames, and a later new id (++largest) may equal a copied id in the same frame.
//  * Matching only between consecutive frames; the 3 px threshold is strict (< 3.0, compared
//    in float32 as FIERY's numpy array) and applied after the global assignment.
// Deviations (cases where FIERY would raise instead of answering): raw ids j in 1..K with no
// pixel (impossible after ExtractInstances) are left out of the cost matrix instead of making
// NaN means; centre means are accumulated in double (FIERY: float32).
#pragma once

#include <ATen/ATen.h>

#include <cstdint>
#include <utility>
#include <vector>

namespace tbp::eval {

// The C++ face of tbp.PostprocessOptions (stages/postprocess/postprocess_options.proto).
struct PostprocessParams {
  double centre_threshold = 0.1;    // a centre needs heat > threshold (strict, in float32)
  int nms_kernel = 3;               // odd max-pool window, stride 1, padding (k-1)/2 acting as -inf
  int max_centres = 100;            // keep the first ones in raster order
  double match_threshold_px = 3.0;  // temporal match needs distance < threshold (strict)
  // kPerFrame: FIERY's (every frame decoded from its own heads, ids linked by the flow).
  // kFlowWarp: the present decoded so, the future frames its instances moved by the flow
  // (flow_warp_instances.h). Either way the segmentation is the head's argmax.
  enum class FutureInstances { kPerFrame, kFlowWarp } future = FutureInstances::kPerFrame;
};

// (row, col) of a centre.
using Centre = std::pair<int64_t, int64_t>;

// Centres: heat <= threshold set to -1, k x k max-pool NMS, keep value == pooled and
// > 0, in row-major order, the first max_centres. centerness: [X, Y] or [1, X, Y].
std::vector<Centre> FindCentres(const at::Tensor& centerness, const PostprocessParams& params = {});

// Instance extraction for one frame. segmentation [2, X, Y] (probabilities or logits; fg = argmax == 1, a
// tie is background), centerness [1, X, Y] or [X, Y], offset [2, X, Y]. Every pixel p takes
// 1 + the index of the centre nearest to p + offset(p) (Euclidean, float32, ties to the lowest
// index, no cut-off), times fg, relabelled to 0..K by sorted unique value. int32 [X, Y];
// all zeros when there is no centre.
at::Tensor ExtractInstances(const at::Tensor& segmentation, const at::Tensor& centerness, const at::Tensor& offset,
                            const PostprocessParams& params = {});

// Temporal consistency. raw: integer [T, X, Y] (per-frame ids of ExtractInstances), flow [T, 2, X, Y]
// (flow[t] moves frame t's pixels to t+1; the last frame's flow is unused). int32 [T, X, Y].
at::Tensor MakeTemporallyConsistent(const at::Tensor& raw, const at::Tensor& flow, double match_threshold_px = 3.0);

// Class index per pixel (the first maximum on ties). segmentation [T, C, X, Y] -> uint8 [T, X, Y].
at::Tensor SegmentationArgmax(const at::Tensor& segmentation);

struct PostprocessResult {
  at::Tensor instance;      // int32 [T, X, Y], temporally consistent ids, 0 = background
  at::Tensor segmentation;  // uint8 [T, X, Y], argmax of the segmentation channels
};

// The whole post-processing on one sample: segmentation [T, 2, X, Y], centerness [T, 1, X, Y],
// offset [T, 2, X, Y], flow [T, 2, X, Y] (HeadsNode's outputs without the batch axis), the
// future frames as params.future says.
PostprocessResult Postprocess(const at::Tensor& segmentation, const at::Tensor& centerness, const at::Tensor& offset,
                              const at::Tensor& flow, const PostprocessParams& params = {});

}  // namespace tbp::eval
