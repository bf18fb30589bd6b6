// Packets and tensors serialize to their protobuf form and back exactly: every supported
// dtype, empty, 0-d and non-contiguous tensors, message payloads and failure records.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "core/tensor_codec.h"
#include "proto/frame.pb.h"

namespace tbp {
namespace {

bool SameBits(const at::Tensor& a, const at::Tensor& b) {
  if (a.scalar_type() != b.scalar_type() || a.sizes() != b.sizes()) return false;
  if (a.numel() == 0) return true;  // an empty tensor may have no storage, and memcmp needs pointers
  at::Tensor ca = a.contiguous(), cb = b.contiguous();
  return std::memcmp(ca.data_ptr(), cb.data_ptr(), ca.numel() * ca.element_size()) == 0;
}

NamedTensor RoundTrip(const NamedTensor& in) {
  auto proto = TensorToProto(in);
  EXPECT_TRUE(proto.ok()) << proto.status();
  // Through bytes, as on disk or across a process boundary.
  TensorProto reparsed;
  EXPECT_TRUE(reparsed.ParseFromString(proto->SerializeAsString()));
  auto out = TensorFromProto(reparsed);
  EXPECT_TRUE(out.ok()) << out.status();
  return *out;
}

class DTypeRoundTrip : public ::testing::TestWithParam<c10::ScalarType> {};

TEST_P(DTypeRoundTrip, ValuesShapeAndSpecSurvive) {
  const c10::ScalarType type = GetParam();
  at::Tensor base = (at::arange(60, at::kDouble).reshape({3, 4, 5}) * 1.37 - 30);
  at::Tensor t = type == c10::kBool ? base.gt(0) : base.to(type);
  for (const at::Tensor& variant : {t, t.transpose(0, 2), t.slice(1, 1, 3), t.select(0, 1),
                                    at::empty({0, 7}, t.options()), t.flatten()[0].clone()}) {
    NamedTensor in;
    in.spec.set_name("feat");
    in.spec.set_layout("CHW");
    in.spec.set_camera("CAM_BACK");
    in.spec.set_frame_index(2);
    in.spec.set_sample_token("tok");
    in.tensor = variant;
    NamedTensor out = RoundTrip(in);
    EXPECT_TRUE(SameBits(out.tensor, variant)) << c10::toString(type) << " " << variant.sizes();
    EXPECT_TRUE(out.tensor.is_contiguous());
    EXPECT_EQ(out.spec.name(), "feat");
    EXPECT_EQ(out.spec.layout(), "CHW");
    EXPECT_EQ(out.spec.camera(), "CAM_BACK");
    EXPECT_EQ(out.spec.frame_index(), 2);
    EXPECT_EQ(out.spec.shape_size(), variant.dim());
  }
}

INSTANTIATE_TEST_SUITE_P(AllDTypes, DTypeRoundTrip,
                         ::testing::Values(c10::kFloat, c10::kDouble, c10::kHalf, c10::kBFloat16, c10::kByte,
                                           c10::kChar, c10::kShort, c10::kInt, c10::kLong, c10::kBool),
                         [](const auto& info) { return std::string(c10::toString(info.param)); });

TEST(TensorCodecTest, SpecialFloatBitsSurvive) {
  at::Tensor t =
      at::tensor({0.0f, -0.0f, std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                  std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::denorm_min()});
  EXPECT_TRUE(SameBits(RoundTrip({TensorSpec(), t}).tensor, t));
}

TEST(TensorCodecTest, WrongByteCountIsDataLossNamingTheTensor) {
  auto proto = TensorToProto({TensorSpec(), at::ones({2, 3})});
  ASSERT_TRUE(proto.ok());
  proto->mutable_spec()->set_name("bev");
  proto->mutable_data()->resize(20);
  auto out = TensorFromProto(*proto);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), StatusCode::kDataLoss);
  EXPECT_EQ(out.status().message(), "tensor 'bev': 20 bytes of data, shape and dtype need 24");
}

TEST(TensorCodecTest, ShapesThatOverflowOrAreNegativeAreRefusedBeforeAllocating) {
  TensorProto proto;
  proto.mutable_spec()->set_name("huge");
  proto.mutable_spec()->set_dtype(FLOAT32);
  // 2^62 x 4 elements: the product wraps to 0 in 64 bits, which matches the empty data.
  proto.mutable_spec()->add_shape(int64_t{1} << 62);
  proto.mutable_spec()->add_shape(4);
  auto out = TensorFromProto(proto);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().message(), "tensor 'huge': shape of 2 dims holds more than 2^48 bytes");
  proto.mutable_spec()->set_shape(0, -5);
  out = TensorFromProto(proto);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().message(), "tensor 'huge' has negative dim -5");
  // A zero dim makes any other dims an empty tensor, as in LibTorch.
  proto.mutable_spec()->set_shape(0, int64_t{1} << 40);
  proto.mutable_spec()->add_shape(0);
  out = TensorFromProto(proto);
  ASSERT_TRUE(out.ok()) << out.status().message();
  EXPECT_EQ(out->tensor.numel(), 0);
  EXPECT_EQ(out->tensor.sizes(), (std::vector<int64_t>{int64_t{1} << 40, 4, 0}));
}

TEST(TensorCodecTest, UnsupportedDTypeIsRefused) {
  auto proto = TensorToProto({TensorSpec(), at::ones({2}, at::kComplexFloat)});
  ASSERT_FALSE(proto.ok());
  EXPECT_NE(proto.status().message().find("has no tbp.DType"), std::string::npos);
}

TEST(TensorCodecTest, PacketWithMessageAndFailureRoundTrips) {
  Packet p;
  p.meta.set_sequence(42);
  p.meta.set_sample_token("abc");
  p.meta.set_scene_token("scene-1");
  p.meta.set_part(3);
  p.meta.set_num_parts(6);
  p.Add("a", at::arange(6, at::kInt).reshape({2, 3}), "XY");
  p.Add("b", at::rand({4, 1, 2}).permute({2, 0, 1}));
  auto ref = std::make_shared<SampleRef>();
  ref->set_sample_token("abc");
  ref->add_camera()->set_image_path("samples/CAM_FRONT/a.jpg");
  p.message = ref;
  p.failure = std::make_shared<PacketFailure>(PacketFailure{"decode", "DATA_LOSS: truncated"});

  auto proto = PacketToProto(p);
  ASSERT_TRUE(proto.ok()) << proto.status();
  PacketProto wire;
  ASSERT_TRUE(wire.ParseFromString(proto->SerializeAsString()));
  auto back = PacketFromProto(wire);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->meta.SerializeAsString(), p.meta.SerializeAsString());
  ASSERT_EQ(back->tensors.size(), 2u);
  EXPECT_TRUE(SameBits(back->tensors[0].tensor, p.tensors[0].tensor));
  EXPECT_TRUE(SameBits(back->tensors[1].tensor, p.tensors[1].tensor));
  EXPECT_EQ(back->tensors[0].spec.layout(), "XY");
  const SampleRef* msg = back->MessageAs<SampleRef>();
  ASSERT_NE(msg, nullptr);
  ASSERT_EQ(msg->camera_size(), 1);
  EXPECT_EQ(msg->camera(0).image_path(), "samples/CAM_FRONT/a.jpg");
  ASSERT_TRUE(back->failed());
  EXPECT_EQ(back->failure->node, "decode");
  EXPECT_EQ(back->failure->reason, "DATA_LOSS: truncated");
}

TEST(PacketTest, GetNamesMissingTensorAndListsPresentOnes) {
  Packet p;
  p.meta.set_sample_token("s1");
  p.Add("image", at::zeros({1}));
  auto missing = p.Get("bev");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().message(), "packet of sample 's1' has no tensor 'bev' (has: image)");
}

TEST(PacketTest, SharingAPacketDoesNotCopyTensorStorage) {
  auto p = std::make_shared<Packet>();
  p->Add("big", at::zeros({1000, 1000}));
  PacketPtr shared = p;
  Packet shallow = *shared;  // what the runtime does when it restamps a packet's parts
  EXPECT_EQ(shallow.tensors[0].tensor.data_ptr(), p->tensors[0].tensor.data_ptr());
}

}  // namespace
}  // namespace tbp
