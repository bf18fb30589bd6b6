// NumPy .npy files (format version 1.0 written, 1.0/2.0/3.0 read), so that outputs and labels
// open with numpy.load and tests can read golden arrays written by Python.
//
// Torch-free: an array here is a dtype, a shape and C-order little-endian bytes. Tensors go
// through core/npy_tensor.h, which reads straight into a tensor's memory with the header
// parsed here. The header is checked before anything is allocated: the shape must be
// integers >= 0 whose byte count fits the file, so a hostile header cannot make the reader
// allocate more than the file holds.
#pragma once

#include <cstdint>
#include <istream>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"

namespace tbp {

enum class NpyDtype { kFloat16, kFloat32, kFloat64, kUint8, kInt8, kInt16, kInt32, kInt64, kBool };

// Bytes per element, and the dtype's NumPy name ("float32", "uint8", ...).
int64_t NpyElementSize(NpyDtype dtype);
const char* NpyDtypeName(NpyDtype dtype);

struct NpyHeader {
  NpyDtype dtype = NpyDtype::kFloat32;
  std::vector<int64_t> shape;
  // 0 when any dimension is 0; saturates at INT64_MAX for a shape no file can hold (a
  // header ReadNpyHeader accepted never does).
  int64_t NumElements() const;
  int64_t NumBytes() const { return NumElements() * NpyElementSize(dtype); }
};

// Reads the magic, version and header of `in`, leaving it at the first data byte.
// `file_bytes` is the file's size: the data the header promises must fit in it. Errors
// name `path` and the problem (DataLoss for a damaged file, Unimplemented for what .npy
// allows and tbp does not: Fortran order, big-endian or other dtypes).
StatusOr<NpyHeader> ReadNpyHeader(std::istream& in, int64_t file_bytes, const std::string& path);

// An opened .npy file whose header has been read; `in` is at the first data byte.
struct NpyFile {
  NpyHeader header;
  std::unique_ptr<std::istream> in;
};
StatusOr<NpyFile> OpenNpy(const std::string& path);

// Reads `header.NumBytes()` data bytes into `data`.
Status ReadNpyData(NpyFile* file, void* data, const std::string& path);

struct NpyArray {
  NpyHeader header;
  std::vector<uint8_t> bytes;  // C order, little endian
};
StatusOr<NpyArray> ReadNpyArray(const std::string& path);

// Writes `header.NumBytes()` bytes at `data` as a C-order array. The file is written to a
// temporary name and renamed, so readers never see a partial file.
Status WriteNpyArray(const std::string& path, const NpyHeader& header, const void* data);

}  // namespace tbp
