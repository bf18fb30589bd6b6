// libFuzzer target: the .npy reader (core/npy.h) on arbitrary bytes. A header that lies
// about its shape, dtype or length must be refused before anything is allocated; what is
// accepted must describe exactly the bytes that follow it.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "core/npy.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  std::istringstream in(bytes);
  auto header = tbp::ReadNpyHeader(in, static_cast<int64_t>(size), "fuzz.npy");
  if (!header.ok()) return 0;
  const int64_t offset = in.tellg();
  // Accepted: the data it promises lies within the input, and reading it succeeds.
  if (offset < 0 || header->NumBytes() > static_cast<int64_t>(size) - offset) std::abort();
  std::vector<char> values(header->NumBytes());
  if (!values.empty() && !in.read(values.data(), static_cast<std::streamsize>(values.size()))) std::abort();
  return 0;
}
