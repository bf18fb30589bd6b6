// core/blas_threads.h against the OpenBLAS the setup installs (scripts/setup.sh): the setter
// reaches the library LibTorch's matmul calls, and a matmul still gives the same numbers.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/blas_threads.h"

namespace tbp {
namespace {

TEST(BlasThreads, SetsOpenBlasThreadCount) {
  // Load libblas through LibTorch first, as every real caller does.
  const torch::Tensor a = torch::randn({64, 64}), b = torch::randn({64, 64});
  const torch::Tensor before = torch::mm(a, b);
  const int saved = BlasThreads();
  ASSERT_GT(saved, 0) << "libblas.so.3 is not OpenBLAS: the reference BLAS is ~20x slower (scripts/setup.sh "
                         "installs libopenblas0-pthread)";
  ASSERT_TRUE(SetBlasThreads(1));
  EXPECT_EQ(BlasThreads(), 1);
  EXPECT_TRUE(torch::allclose(torch::mm(a, b), before, 1e-5, 1e-5));
  ASSERT_TRUE(SetBlasThreads(2));
  EXPECT_EQ(BlasThreads(), 2);
  EXPECT_FALSE(SetBlasThreads(0));
  EXPECT_EQ(BlasThreads(), 2);
  SetBlasThreads(saved);
}

}  // namespace
}  // namespace tbp
