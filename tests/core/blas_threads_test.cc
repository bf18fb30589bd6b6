// core/blas_threads.h against the OpenBLAS the setup installs (scripts/setup.sh): the setter
// reaches the library LibTorch's matmul calls, and a matmul still gives the same numbers.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdlib>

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

// main()'s default: one thread, unless the user asked OpenBLAS for a count.
TEST(BlasThreads, DefaultIsOneThreadUnlessTheUserSetIt) {
  ASSERT_GT(BlasThreads(), 0) << "libblas.so.3 is not OpenBLAS";
  const int saved = BlasThreads();
  ASSERT_EQ(unsetenv("OPENBLAS_NUM_THREADS"), 0);
  ASSERT_EQ(unsetenv("GOTO_NUM_THREADS"), 0);
  ASSERT_TRUE(SetBlasThreads(2));
  ApplyDefaultBlasThreads();
  EXPECT_EQ(BlasThreads(), 1);
  for (const char* variable : {"OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS"}) {
    ASSERT_TRUE(SetBlasThreads(2));
    ASSERT_EQ(setenv(variable, "2", 1), 0);
    ApplyDefaultBlasThreads();
    EXPECT_EQ(BlasThreads(), 2) << variable << " set: the user's count stays";
    ASSERT_EQ(unsetenv(variable), 0);
  }
  SetBlasThreads(saved);
}

}  // namespace
}  // namespace tbp
