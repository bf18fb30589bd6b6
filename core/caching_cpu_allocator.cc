#include "core/caching_cpu_allocator.h"

#include <c10/core/Allocator.h>
#include <c10/core/CPUAllocator.h>
#include <c10/util/Exception.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <list>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "core/torch_compat.h"

namespace tbp {
namespace {

constexpr size_t kHeader = 64;            // bytes before the data: the block's size; keeps 64-byte alignment
constexpr size_t kMinCached = 256 << 10;  // smaller requests go straight to malloc and free
constexpr size_t kGranule = 64 << 10;     // large sizes are rounded up to this

struct Block {
  size_t size;  // bytes, header included
  char* base;
};

struct Cache {
  std::mutex mutex;
  int64_t limit = 0;
  std::list<Block> lru;  // free blocks, most recently freed first
  std::multimap<size_t, std::list<Block>::iterator> by_size;
  CpuCacheStats stats;
};

// Never destroyed: tensors may still be freed while static objects are torn down at exit.
Cache& TheCache() {
  static Cache* cache = new Cache();
  return *cache;
}

void Forget(Cache& c, std::list<Block>::iterator block) {
  auto [first, last] = c.by_size.equal_range(block->size);
  for (auto it = first; it != last; ++it) {
    if (it->second == block) {
      c.by_size.erase(it);
      break;
    }
  }
  c.stats.cached_bytes -= static_cast<int64_t>(block->size);
  c.lru.erase(block);
}

// Frees least recently freed blocks until the cache is within its limit; returns them so that
// free() runs outside the lock.
std::vector<char*> TrimLocked(Cache& c) {
  std::vector<char*> evicted;
  while (c.stats.cached_bytes > c.limit && !c.lru.empty()) {
    evicted.push_back(c.lru.back().base);
    Forget(c, std::prev(c.lru.end()));
  }
  return evicted;
}

void Delete(void* data) {
  if (data == nullptr) return;
  char* base = static_cast<char*>(data) - kHeader;
  const size_t size = *reinterpret_cast<size_t*>(base);
  if (size < kMinCached + kHeader) {
    std::free(base);
    return;
  }
  Cache& c = TheCache();
  std::vector<char*> evicted;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    c.stats.in_use_bytes -= static_cast<int64_t>(size);
    c.lru.push_front({size, base});
    c.by_size.emplace(size, c.lru.begin());
    c.stats.cached_bytes += static_cast<int64_t>(size);
    evicted = TrimLocked(c);
  }
  for (char* e : evicted) std::free(e);
}

class CachingCpuAllocator final : public compat::Allocator {
 public:
  c10::DataPtr AllocateBytes(size_t n) const override {
    if (n == 0) return {nullptr, nullptr, &Delete, c10::Device(c10::DeviceType::CPU)};
    size_t total = n + kHeader;
    char* base = nullptr;
    if (n >= kMinCached) {
      total = (total + kGranule - 1) / kGranule * kGranule;
      Cache& c = TheCache();
      std::lock_guard<std::mutex> lock(c.mutex);
      const auto fit = c.by_size.lower_bound(total);
      if (fit != c.by_size.end() && fit->first <= total + total / 4) {
        // Of the blocks of that size the most recently freed (the last of its equal range):
        // the warmest in cache, and the least recently freed are the next to be evicted.
        const auto it = std::prev(c.by_size.upper_bound(fit->first));
        base = it->second->base;
        total = it->first;
        Forget(c, it->second);
        ++c.stats.hits;
      } else {
        ++c.stats.misses;
      }
      c.stats.in_use_bytes += static_cast<int64_t>(total);
    }
    if (base == nullptr) {
      void* p = nullptr;
      if (posix_memalign(&p, 64, total) != 0 || p == nullptr) {
        if (n >= kMinCached) {
          std::lock_guard<std::mutex> lock(TheCache().mutex);
          TheCache().stats.in_use_bytes -= static_cast<int64_t>(total);
        }
        TORCH_CHECK(false, "CPU allocator: out of memory allocating ", n, " bytes");
      }
      base = static_cast<char*>(p);
    }
    *reinterpret_cast<size_t*>(base) = total;
    char* data = base + kHeader;
    return {data, data, &Delete, c10::Device(c10::DeviceType::CPU)};
  }

  c10::DeleterFnPtr raw_deleter() const override { return &Delete; }
};

}  // namespace

int64_t DefaultCpuCacheLimitBytes() {
  constexpr int64_t kDefaultMb = 1024, kMaxMb = int64_t{1} << 30;  // the largest is a petabyte
  if (const char* env = std::getenv("TBP_CPU_CACHE_MB")) {
    char* end = nullptr;
    errno = 0;
    const long long mb = std::strtoll(env, &end, 10);
    if (end != env && *end == '\0' && errno == 0 && mb >= 0 && mb <= kMaxMb) return static_cast<int64_t>(mb) << 20;
    std::fprintf(stderr, "tbp: TBP_CPU_CACHE_MB='%s' is not a number of MB in [0, %lld]; using %lld\n", env,
                 static_cast<long long>(kMaxMb), static_cast<long long>(kDefaultMb));
  }
  return kDefaultMb << 20;
}

void InstallCachingCpuAllocator(int64_t cache_limit_bytes) {
  static CachingCpuAllocator* allocator = nullptr;
  Cache& c = TheCache();
  std::vector<char*> evicted;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    c.limit = std::max<int64_t>(0, cache_limit_bytes);
    evicted = TrimLocked(c);
  }
  for (char* e : evicted) std::free(e);
  // A limit of 0 before the first install leaves LibTorch's own allocator in place.
  if (allocator == nullptr && cache_limit_bytes > 0) {
    allocator = new CachingCpuAllocator();  // never freed: tensors may outlive every static object
    c10::SetCPUAllocator(allocator, /*priority=*/1);
  }
}

CpuCacheStats CachingCpuAllocatorStats() {
  Cache& c = TheCache();
  std::lock_guard<std::mutex> lock(c.mutex);
  return c.stats;
}

void ReleaseCachedCpuMemory() {
  Cache& c = TheCache();
  std::vector<char*> evicted;
  {
    std::lock_guard<std::mutex> lock(c.mutex);
    for (const Block& b : c.lru) evicted.push_back(b.base);
    c.lru.clear();
    c.by_size.clear();
    c.stats.cached_bytes = 0;
  }
  for (char* e : evicted) std::free(e);
}

}  // namespace tbp
