// The caching CPU allocator (core/caching_cpu_allocator.h): large blocks come back from the
// cache for requests of about their size, small ones bypass it, the idle cache stays within its
// limit, data is 64-byte aligned, and LibTorch tensors use it once it is installed.
#include "core/caching_cpu_allocator.h"

#include <c10/core/CPUAllocator.h>
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdint>
#include <cstdlib>

namespace tbp {
namespace {

class CachingCpuAllocatorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    InstallCachingCpuAllocator(int64_t{64} << 20);
    ReleaseCachedCpuMemory();
  }
  void TearDown() override { InstallCachingCpuAllocator(DefaultCpuCacheLimitBytes()); }
};

TEST_F(CachingCpuAllocatorTest, ALargeFreedBlockServesTheNextRequestOfAboutItsSize) {
  void* first = nullptr;
  {
    const torch::Tensor t = torch::empty({4 << 20}, torch::kFloat);  // 16 MB
    first = t.data_ptr();
    EXPECT_EQ(reinterpret_cast<uintptr_t>(first) % 64, 0u);
  }
  const CpuCacheStats before = CachingCpuAllocatorStats();
  EXPECT_GE(before.cached_bytes, int64_t{16} << 20);
  {
    const torch::Tensor t = torch::empty({(4 << 20) - 1000}, torch::kFloat);  // a little smaller: reused
    EXPECT_EQ(t.data_ptr(), first);
    EXPECT_EQ(CachingCpuAllocatorStats().hits, before.hits + 1);
    EXPECT_EQ(CachingCpuAllocatorStats().cached_bytes, before.cached_bytes - (int64_t{16} << 20) - (64 << 10));
  }
  {
    const torch::Tensor t = torch::empty({2 << 20}, torch::kFloat);  // half the size: a new block
    EXPECT_NE(t.data_ptr(), first);
    EXPECT_EQ(CachingCpuAllocatorStats().misses, before.misses + 1);
  }
}

TEST_F(CachingCpuAllocatorTest, OfTwoFreedBlocksOfASizeTheLastFreedComesBackFirst) {
  void* first = nullptr;
  void* second = nullptr;
  {
    torch::Tensor a = torch::empty({1 << 20}, torch::kFloat), b = torch::empty({1 << 20}, torch::kFloat);
    first = a.data_ptr();
    second = b.data_ptr();
    a.reset();  // freed first
  }             // b freed last
  const torch::Tensor c = torch::empty({1 << 20}, torch::kFloat);
  EXPECT_EQ(c.data_ptr(), second);
  EXPECT_NE(c.data_ptr(), first);
}

TEST_F(CachingCpuAllocatorTest, SmallBlocksBypassTheCacheAndZeroBytesIsNull) {
  const CpuCacheStats before = CachingCpuAllocatorStats();
  {
    const torch::Tensor t = torch::ones({1000});
    EXPECT_EQ(t.sum().item<float>(), 1000.0f);
  }
  const CpuCacheStats after = CachingCpuAllocatorStats();
  EXPECT_EQ(after.hits + after.misses, before.hits + before.misses);
  EXPECT_EQ(after.cached_bytes, before.cached_bytes);
  c10::DataPtr empty = c10::GetCPUAllocator()->allocate(0);
  EXPECT_EQ(empty.get(), nullptr);
}

TEST_F(CachingCpuAllocatorTest, TheIdleCacheStaysWithinItsLimit) {
  InstallCachingCpuAllocator(int64_t{20} << 20);
  const int64_t in_use = CachingCpuAllocatorStats().in_use_bytes;
  {
    std::vector<torch::Tensor> live;
    for (int i = 0; i < 4; ++i) live.push_back(torch::empty({(2 << 20) + i * 300000}, torch::kFloat));  // ~8-13 MB
  }
  const CpuCacheStats s = CachingCpuAllocatorStats();
  EXPECT_LE(s.cached_bytes, int64_t{20} << 20);
  EXPECT_GT(s.cached_bytes, 0);
  EXPECT_EQ(s.in_use_bytes, in_use);
  ReleaseCachedCpuMemory();
  EXPECT_EQ(CachingCpuAllocatorStats().cached_bytes, 0);
}

TEST_F(CachingCpuAllocatorTest, RawAllocateAndDeallocateRoundTrip) {
  c10::Allocator* a = c10::GetCPUAllocator();
  ASSERT_NE(a->raw_deleter(), nullptr);
  void* p = a->raw_allocate(1 << 20);
  static_cast<char*>(p)[(1 << 20) - 1] = 7;  // the whole request is usable
  a->raw_deallocate(p);
  EXPECT_GE(CachingCpuAllocatorStats().cached_bytes, 1 << 20);
}

TEST(CachingCpuAllocatorLimit, ReadsTbpCpuCacheMb) {
  setenv("TBP_CPU_CACHE_MB", "12", 1);
  EXPECT_EQ(DefaultCpuCacheLimitBytes(), int64_t{12} << 20);
  setenv("TBP_CPU_CACHE_MB", "0", 1);
  EXPECT_EQ(DefaultCpuCacheLimitBytes(), 0);
  setenv("TBP_CPU_CACHE_MB", "lots", 1);
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(DefaultCpuCacheLimitBytes(), int64_t{1024} << 20);
  EXPECT_NE(::testing::internal::GetCapturedStderr().find("TBP_CPU_CACHE_MB='lots' is not a number of MB"),
            std::string::npos);
  setenv("TBP_CPU_CACHE_MB", "99999999999999", 1);  // would overflow bytes
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(DefaultCpuCacheLimitBytes(), int64_t{1024} << 20);
  ::testing::internal::GetCapturedStderr();
  unsetenv("TBP_CPU_CACHE_MB");
  EXPECT_EQ(DefaultCpuCacheLimitBytes(), int64_t{1024} << 20);
}

}  // namespace
}  // namespace tbp
