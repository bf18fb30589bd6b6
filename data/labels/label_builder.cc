#include "data/labels/label_builder.h"

#include "data/labels/box_raster.h"
#include "data/labels/instance_targets.h"

namespace tbp::labels {
namespace {

// Appends the planes of one frame (each [rows, cols], continuous, of type T) to `array`.
template <typename T>
void Append(std::initializer_list<cv::Mat> planes, LabelArray<T>* array) {
  for (const cv::Mat& plane : planes) {
    const T* p = plane.ptr<T>();
    array->values.insert(array->values.end(), p, p + plane.total());
  }
}

}  // namespace

StatusOr<SampleLabels> BuildLabels(const std::vector<LabelFrame>& frames, int present, const LabelOptions& options) {
  TBP_RET_CHECK(present >= 0 && present < static_cast<int>(frames.size()),
                "present frame " << present << " outside a window of " << frames.size());
  TBP_RET_CHECK(options.grid.rows() > 0 && options.grid.cols() > 0, "empty BEV grid");
  const geometry::BevGrid& grid = options.grid;
  const int n = static_cast<int>(frames.size());

  InstanceIds ids;
  std::vector<cv::Mat> instance(n);
  for (int t = 0; t < n; ++t) instance[t] = RasterizeInstances(frames[t], grid, options.filter_invisible, &ids);
  // Motion t -> t+1 for every frame but the last.
  std::vector<Pose6> motion(n, Pose6{0, 0, 0, 0, 0, 0});
  for (int t = 0; t + 1 < n; ++t) motion[t] = FutureEgoMotion(frames[t].ego_pose, &frames[t + 1].ego_pose);

  const int f = n - present;
  std::vector<cv::Mat> inst(f), seg(f), heat(f);
  std::vector<VectorPlanes> offset(f), flow(f);
  for (int k = 0; k < f; ++k) {
    const int t = present + k;
    const Centres centres = InstanceCentres(instance[t]);
    inst[k] = instance[t];
    cv::Mat vehicle = instance[t] > 0;  // 255 where true
    seg[k] = vehicle / 255;
    heat[k] = CentreHeatmap(instance[t], centres, options.centre_sigma);
    offset[k] = OffsetTarget(instance[t], centres);
    if (t + 1 < n) {
      // Frame t+1 into frame t: the inverse of E_t, one step.
      const NearestWarp back(MatrixToPose6(Pose6ToMatrix(motion[t]).inverse()), grid, options.warp);
      flow[k] = FlowTarget(instance[t], centres, back.Apply(instance[t + 1]));
    } else {
      flow[k] = IgnoredVector(grid.rows(), grid.cols());
    }
  }
  // Future frames into the present frame.
  const std::vector<Pose6> to_present =
      FutureToPresent(std::vector<Pose6>(motion.begin() + present, motion.begin() + (n - 1)));
  for (int k = 1; k < f; ++k) {
    const NearestWarp warp(to_present[k - 1], grid, options.warp);
    inst[k] = warp.Apply(inst[k]);
    seg[k] = warp.Apply(seg[k]);
    heat[k] = warp.Apply(heat[k]);
    // Cells brought in from beyond the grid have no known offset or flow: ignored, as the
    // background is. FIERY's zeros padding made them zero targets along the grid's edges, up
    // to a quarter of the grid at +2 s on the synthetic world, all of it on background.
    for (cv::Mat& plane : offset[k]) plane = warp.Apply(plane, kIgnore);
    for (cv::Mat& plane : flow[k]) plane = warp.Apply(plane, kIgnore);
  }
  const int64_t rows = grid.rows(), cols = grid.cols();
  SampleLabels out;
  out.segmentation.shape = {f, rows, cols};
  out.instance.shape = {f, rows, cols};
  out.centerness.shape = {f, 1, rows, cols};
  out.offset.shape = {f, 2, rows, cols};
  out.flow.shape = {f, 2, rows, cols};
  for (int k = 0; k < f; ++k) {
    Append<uint8_t>({seg[k]}, &out.segmentation);
    Append<int32_t>({inst[k]}, &out.instance);
    Append<float>({heat[k]}, &out.centerness);
    Append<float>({offset[k][0], offset[k][1]}, &out.offset);
    Append<float>({flow[k][0], flow[k][1]}, &out.flow);
  }
  return out;
}

}  // namespace tbp::labels
