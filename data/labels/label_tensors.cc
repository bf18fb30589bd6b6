#include "data/labels/label_tensors.h"

#include <ATen/ATen.h>

#include <cstring>

namespace tbp::labels {
namespace {

template <typename T>
at::Tensor Copy(const LabelArray<T>& array, c10::ScalarType dtype) {
  at::Tensor out = at::empty(array.shape, at::TensorOptions().dtype(dtype));
  TORCH_CHECK(out.numel() == static_cast<int64_t>(array.values.size()), "label array of shape ", out.sizes(), " holds ",
              array.values.size(), " values");
  std::memcpy(out.data_ptr(), array.values.data(), array.values.size() * sizeof(T));
  return out;
}

}  // namespace

at::Tensor ToTensor(const LabelArray<uint8_t>& array) { return Copy(array, at::kByte); }
at::Tensor ToTensor(const LabelArray<int32_t>& array) { return Copy(array, at::kInt); }
at::Tensor ToTensor(const LabelArray<float>& array) { return Copy(array, at::kFloat); }

StatusOr<SampleLabelTensors> BuildLabelTensors(const std::vector<LabelFrame>& frames, int present,
                                               const LabelOptions& options) {
  TBP_ASSIGN_OR_RETURN(const SampleLabels labels, BuildLabels(frames, present, options));
  SampleLabelTensors out;
  out.segmentation = ToTensor(labels.segmentation);
  out.instance = ToTensor(labels.instance);
  out.centerness = ToTensor(labels.centerness);
  out.offset = ToTensor(labels.offset);
  out.flow = ToTensor(labels.flow);
  return out;
}

at::Tensor RasterizeMapTensor(const MapLayers& map, const Eigen::Matrix4d& ego_pose, const geometry::BevGrid& grid) {
  return ToTensor(RasterizeMap(map, ego_pose, grid));
}

}  // namespace tbp::labels
