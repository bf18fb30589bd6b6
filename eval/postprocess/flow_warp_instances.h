// Future instances by moving the present ones with the predicted flow, the alternative to
// FIERY's per-frame decoding (instance_postprocess.h) that PowerBEV proposed: each present
// instance keeps its cells and id, and moves rigidly, frame by frame, by the mean predicted
// flow over the cells it covers in the frame it moves from.
//
// Why it exists (docs/evaluation.md): a model's far-future heatmaps and segmentation fade
// and blur, while its flow can still say where a vehicle goes, and says "nowhere" for a parked
// one; moving whole instances keeps their shapes and their ids. What it cannot do: make a
// vehicle that is not in the present appear, or change a vehicle's shape or heading.
//
// Conventions as instance_postprocess.h: [.., X, Y], flow in pixels, channel 0 = rows,
// flow[t] moves frame t's pixels to t+1. An instance's accumulated displacement is rounded
// half to even (std::nearbyint) once for all its cells, so its shape moves unchanged.
#pragma once

#include <ATen/ATen.h>

namespace tbp::eval {

// present: integer [X, Y] (ids, 0 = background), flow: floating [T, 2, X, Y]. Returns int32
// [T, X, Y]: frame 0 is `present`; in frame t >= 1 instance i covers its present cells shifted
// by round(the sum over s < t of the mean of flow[s] over the cells of its shifted shape in
// frame s that lie inside the grid, whether or not a smaller id holds them), the ones inside
// the grid. Where instances meet, a cell goes to the smaller id. An instance whose cells have
// all left the grid, or whose mean flow is not finite, stays gone.
at::Tensor WarpInstancesByFlow(const at::Tensor& present, const at::Tensor& flow);

}  // namespace tbp::eval
