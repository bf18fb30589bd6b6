// .npy files written here load in NumPy with the same values and shapes, and files NumPy
// writes load here (checked with Debian's python3-numpy, /usr/bin/python3).
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <cstdlib>
#include <fstream>

#include "core/npy_tensor.h"

namespace tbp {
namespace {

const char* kPython = "/usr/bin/python3";

TEST(NpyTest, RoundTripsEveryDTypeAndShape) {
  const std::string dir = ::testing::TempDir();
  for (const at::Tensor& t : {at::arange(24, at::kFloat).reshape({2, 3, 4}), at::arange(5, at::kLong),
                              at::ones({}, at::kDouble) * 3, at::zeros({0, 3}, at::kInt),
                              at::arange(6, at::kByte).reshape({3, 2}), at::arange(4).lt(2), at::rand({3, 2}).t()}) {
    const std::string path = dir + "/rt.npy";
    ASSERT_TRUE(WriteNpy(path, t).ok());
    auto back = ReadNpy(path);
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_TRUE(at::equal(*back, t.contiguous())) << t.sizes();
  }
}

TEST(NpyTest, NumpyReadsWhatWeWriteAndWeReadWhatNumpyWrites) {
  const std::string dir = ::testing::TempDir();
  at::Tensor seg = at::arange(2 * 3 * 4, at::kFloat).reshape({2, 3, 4}) / 7;
  ASSERT_TRUE(WriteNpy(dir + "/ours.npy", seg).ok());
  const std::string script = dir + "/check.py";
  std::ofstream(script) << "import numpy as np, sys\n"
                           "d = sys.argv[1]\n"
                           "a = np.load(d + '/ours.npy')\n"
                           "assert a.dtype == np.float32 and a.shape == (2, 3, 4), (a.dtype, a.shape)\n"
                           "assert np.allclose(a, np.arange(24, dtype=np.float32).reshape(2, 3, 4) / 7)\n"
                           "np.save(d + '/theirs.npy', np.arange(10, dtype=np.int32).reshape(2, 5) * 3)\n";
  ASSERT_EQ(std::system((std::string(kPython) + " " + script + " " + dir).c_str()), 0);
  auto theirs = ReadNpy(dir + "/theirs.npy");
  ASSERT_TRUE(theirs.ok()) << theirs.status();
  EXPECT_TRUE(at::equal(*theirs, at::arange(10, at::kInt).reshape({2, 5}) * 3));
}

TEST(NpyTest, TruncatedFileIsDataLossNamingTheFile) {
  const std::string path = ::testing::TempDir() + "/trunc.npy";
  ASSERT_TRUE(WriteNpy(path, at::ones({100})).ok());
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() - 8);
  auto r = ReadNpy(path);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(r.status().message().find("trunc.npy: truncated data"), std::string::npos);
}

}  // namespace
}  // namespace tbp
