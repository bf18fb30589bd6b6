#include "stages/image_decode/image_decode_node.h"

#include <ATen/ATen.h>

#include <filesystem>

#include "core/device.h"
#include "core/registry.h"
#include "data/images/image_ops.h"
#include "data/nuscenes/consistency_checks.h"
#include "data/nuscenes/file_checks.h"
#include "geometry/rigid_transform.h"
#include "proto/frame.pb.h"

namespace tbp::stages {

NodeContract ImageDecodeNode::Contract() {
  return NodeContract("Decodes, resizes, crops and normalises each camera image of a sample (fan-out per camera).")
      .Input(kSample, "tbp.SampleRef")
      .TensorOutput(kImages,
                    "image: compute[3, H, W]; intrinsics: float32[3, 3]; sensor_to_ego: float32[4, 4]; "
                    "ego_to_global: float32[4, 4]",
                    "one packet per camera")
      .Options<ImageDecodeOptions>()
      .Binding<ImageDecodeOptions>([](const ImageDecodeOptions& o) {
        return ContractBinding{{{"H", o.height()}, {"W", o.width()}}, {}};
      })
      .Unlimited();
}

Status ImageDecodeNode::Open(OpenContext& ctx) {
  options_ = ctx.Options<ImageDecodeOptions>();
  TBP_RET_CHECK(options_.mean_size() == 0 || options_.mean_size() == 3, "mean needs 3 values (RGB)");
  TBP_RET_CHECK(options_.std_size() == 0 || options_.std_size() == 3, "std needs 3 values (RGB)");
  for (int c = 0; c < 3; ++c) {
    mean_[c] = options_.mean_size() ? options_.mean(c) : images::kImageNetMean[c];
    std_[c] = options_.std_size() ? options_.std(c) : images::kImageNetStd[c];
    TBP_RET_CHECK(std_[c] > 0, "std must be positive");
  }
  pin_images_ = RunDevice(ctx.params()).is_cuda();
  return OkStatus();
}

Status ImageDecodeNode::Process(ProcessContext& ctx) {
  const PacketPtr in = ctx.InputPtr(kSample);
  const SampleRef* ref = in->MessageAs<SampleRef>();
  TBP_RET_CHECK(ref != nullptr, "input packet carries no tbp.SampleRef");
  TBP_RET_CHECK(ref->camera_size() > 0, "sample '" << ref->sample_token() << "' has no cameras");
  for (const CameraFrame& cam : ref->camera()) {
    const CameraCalibration& calib = cam.calibration();
    const StatusOr<std::string> path = nuscenes::DataFilePath(ref->dataroot(), cam.image_path());
    if (!path.ok())
      return path.status().WithPrefix(StrCat() << "sample '" << ref->sample_token() << "' " << calib.camera());
    TBP_ASSIGN_OR_RETURN(cv::Mat image, images::ReadCameraImage(*path));
    TBP_ASSIGN_OR_RETURN(images::ResizeCrop plan,
                         images::PlanResizeCrop(image.cols, image.rows, options_.width(), options_.height()));
    TBP_RET_CHECK(calib.intrinsic_size() == 9, calib.camera()
                                                   << " has " << calib.intrinsic_size() << " intrinsic values, not 9");
    TBP_RETURN_IF_ERROR(geometry::CheckRigidTransform(calib.sensor_to_ego(), calib.camera() + " sensor_to_ego"));
    TBP_RETURN_IF_ERROR(geometry::CheckRigidTransform(calib.ego_to_global(), calib.camera() + " ego_to_global"));
    std::array<double, 9> k;
    for (int i = 0; i < 9; ++i) k[i] = calib.intrinsic(i);
    if (auto problem = nuscenes::IntrinsicProblem(k)) {
      return InvalidArgumentError(StrCat() << "sample '" << ref->sample_token() << "' " << calib.camera()
                                           << ": camera intrinsic " << *problem);
    }
    const std::array<double, 9> adjusted = images::PreparedIntrinsics(k, calib.image_width(), image.cols, plan);
    at::Tensor intrinsics = at::empty({3, 3}, at::kFloat);
    for (int i = 0; i < 9; ++i) intrinsics.data_ptr<float>()[i] = static_cast<float>(adjusted[i]);

    at::Tensor prepared = images::PrepareImage(image, plan, mean_, std_);
    // Staged here, on the decoders' threads, so the backbone's upload is one asynchronous copy.
    if (pin_images_) prepared = prepared.pin_memory();

    Packet out = ctx.NewPacket();
    out.message = in->message;
    for (auto [name, tensor, layout] :
         {std::make_tuple("image", prepared, "CHW"), std::make_tuple("intrinsics", intrinsics, ""),
          std::make_tuple("sensor_to_ego", geometry::RigidTransformTensor(calib.sensor_to_ego(), at::kFloat), ""),
          std::make_tuple("ego_to_global", geometry::RigidTransformTensor(calib.ego_to_global(), at::kFloat), "")}) {
      NamedTensor t;
      t.spec.set_name(name);
      t.spec.set_layout(layout);
      t.spec.set_camera(calib.camera());
      t.spec.set_sample_token(ref->sample_token());
      t.tensor = tensor;
      out.Add(std::move(t));
    }
    TBP_RETURN_IF_ERROR(ctx.Emit(kImages, std::move(out)));
  }
  return OkStatus();
}

TBP_REGISTER_NODE(ImageDecodeNode);

}  // namespace tbp::stages
