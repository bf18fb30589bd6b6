// A caching CPU allocator for LibTorch: freed blocks of 256 KB and more are kept and handed out
// again for requests of about the same size, instead of going back to the operating system.
//
// Why: glibc serves every allocation above 32 MB (and, after warm-up, most above a few) with a
// fresh mmap and returns it with munmap, so each new tensor is page-faulted in page by page.
// On the virtual machines this project runs on a page fault costs about 15 us (the
// hypervisor's page-table path; perf shows it as pvm_irq_enable), so a fresh [5, 64, 200, 200]
// float tensor (51 MB) costs about 190 ms before any arithmetic: at::relu on it runs at 15 ns
// per element instead of 0.3. Inference runs the same shapes sample after sample, so after
// the first sample nearly every large tensor comes from the cache and nothing is faulted in.
//
//   Reuse     a cached block serves a request when it is at least as large and at most 1/4
//             larger (sizes are rounded up to 64 KB first); otherwise a new block is allocated.
//   Bound     the cache holds at most `cache_limit_bytes` of free blocks (least recently
//             freed go first); memory in use is not limited, only what is kept idle.
//   Alignment 64 bytes, as LibTorch's own allocator (AVX-512 loads).
//   Threads   one mutex; large allocations are rare enough (hundreds per sample) for it.
//   Profiler  LibTorch's memory profiler does not see these blocks.
// Install it once, early in main() (tensors allocated before keep their own deleter).
#pragma once

#include <cstdint>

namespace tbp {

struct CpuCacheStats {
  int64_t hits = 0;          // large requests served from the cache
  int64_t misses = 0;        // large requests that allocated
  int64_t cached_bytes = 0;  // free blocks held now
  int64_t in_use_bytes = 0;  // large blocks handed out and not yet freed
};

// TBP_CPU_CACHE_MB when set (0 turns the cache off), else 1024 MB; a value that is not a
// number of MB is reported on stderr and the default used.
int64_t DefaultCpuCacheLimitBytes();

// Makes the caching allocator LibTorch's CPU allocator; later calls only change the limit. A
// limit of 0 at the first call installs nothing (LibTorch's own allocator stays).
void InstallCachingCpuAllocator(int64_t cache_limit_bytes = DefaultCpuCacheLimitBytes());

// Zeros when it is not installed.
CpuCacheStats CachingCpuAllocatorStats();

// Frees every cached block (memory in use is untouched).
void ReleaseCachedCpuMemory();

}  // namespace tbp
