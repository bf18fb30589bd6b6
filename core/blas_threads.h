// The thread count of the BLAS behind LibTorch's CPU matmul and linear layers.
//
// Debian's LibTorch calls the system libblas.so.3; with OpenBLAS (what the setup installs) that
// library runs its own pthread pool, separate from LibTorch's OpenMP threads and our TBB
// workers. On the 2-core machine the two pools fight over the cores in every small GEMM the
// tiny models make: torch::linear [12500, 32] x [32, 96] takes 4.5 ms with OpenBLAS on 2
// threads and 0.9 ms on 1, and STPT's forward + backward 682 against 310 ms
// (tbp_bench_training_hotspots). Parallelism comes from the flow graph (TBB) and
// at::parallel_for instead, so the default is one thread.
#pragma once

namespace tbp {

// Sets the BLAS's process-wide thread count. Returns false, changing nothing, when the BLAS
// in the process has no such setter (the reference BLAS, which is single-threaded anyway) or
// is OpenBLAS's OpenMP build, whose setter would change the caller's OpenMP thread count and
// so LibTorch's (that build shares LibTorch's OpenMP pool instead of running its own).
bool SetBlasThreads(int threads);

// The BLAS's current thread count, or 0 when it cannot tell (no OpenBLAS).
int BlasThreads();

// main()'s default: 1 thread, unless the user set OPENBLAS_NUM_THREADS or GOTO_NUM_THREADS
// (OpenBLAS has already read it and it is left alone). Call it before any worker thread starts.
void ApplyDefaultBlasThreads();

}  // namespace tbp
