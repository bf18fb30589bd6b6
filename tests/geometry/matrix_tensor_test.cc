// geometry/matrix_tensor.h: row-major layout both ways, dtypes, and the shape error.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "geometry/matrix_tensor.h"

namespace tbp::geometry {
namespace {

TEST(MatrixTensor, RowMajorBothWays) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = 10 * r + c + 0.25;
  }
  const at::Tensor t = Matrix4dToTensor(m);
  EXPECT_EQ(t.scalar_type(), at::kDouble);
  EXPECT_EQ(t.sizes(), at::IntArrayRef({4, 4}));
  EXPECT_DOUBLE_EQ(t[1][3].item<double>(), 13.25);  // row 1, column 3
  EXPECT_DOUBLE_EQ(t[3][1].item<double>(), 31.25);
  EXPECT_TRUE(TensorToMatrix4d(t).isApprox(m, 0));
  const at::Tensor f = Matrix4dToTensor(m, at::kFloat);
  EXPECT_EQ(f.scalar_type(), at::kFloat);
  EXPECT_TRUE(TensorToMatrix4d(f).isApprox(m, 1e-6));
  // A transposed (non-contiguous) view reads as the transposed matrix.
  EXPECT_TRUE(TensorToMatrix4d(t.t()).isApprox(m.transpose(), 0));
}

TEST(MatrixTensor, WrongShapeNamesIt) {
  try {
    TensorToMatrix4d(torch::zeros({3, 4}));
    FAIL() << "no error";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("expected a [4, 4] tensor, got [3, 4]"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tbp::geometry
