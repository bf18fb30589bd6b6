// ImageDecodeNode: one sample's camera images, decoded and prepared for the backbone.
//
//   Ports    (their tensor types: Contract(), `tbp list`)
//            SAMPLE  tbp.SampleRef (NuScenesSourceNode)
//            IMAGES  a fan-out of one packet per camera, in the sample's camera order: the RGB
//                    image normalised, the intrinsics of the prepared image, camera -> ego,
//                    ego -> global at the image time; spec.camera names the channel; the
//                    SampleRef rides along as the packet's message
//   Options  ImageDecodeOptions (height, width, mean, std)
//   Device   the host's, always; in a GPU run the images are made in page-locked memory so the
//            backbone uploads them with one asynchronous copy (docs/gpu.md).
//   Concurrency: unlimited. A missing, truncated or undecodable image fails the sample
//   with the image's path (the run goes on unless --fail-fast).
// Example:
//   node { name: "decode" node: "ImageDecodeNode" input_stream: "SAMPLE:sample"
//          output_stream: "IMAGES:images"
//          options { [type.googleapis.com/tbp.ImageDecodeOptions] { height: 224 width: 480 } } }
#pragma once

#include <array>

#include "core/node.h"
#include "stages/image_decode/image_decode_options.pb.h"

namespace tbp::stages {

class ImageDecodeNode final : public Node {
 public:
  // Ports, as the contract names them (configs write these tags).
  static constexpr const char* kSample = "SAMPLE";
  static constexpr const char* kImages = "IMAGES";

  static NodeContract Contract();
  Status Open(OpenContext& ctx) override;
  Status Process(ProcessContext& ctx) override;

 private:
  ImageDecodeOptions options_;
  bool pin_images_ = false;  // a GPU run: images in page-locked memory, for the backbone's upload
  std::array<float, 3> mean_{}, std_{};
};

}  // namespace tbp::stages
