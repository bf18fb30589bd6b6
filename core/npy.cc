#include "core/npy.h"

#include <ATen/ATen.h>

#include <cstring>
#include <fstream>
#include <regex>
#include <sstream>

namespace tbp {
namespace {

struct NpyType {
  c10::ScalarType scalar;
  const char* descr;
};

constexpr NpyType kNpyTypes[] = {
    {c10::kFloat, "<f4"}, {c10::kDouble, "<f8"}, {c10::kHalf, "<f2"}, {c10::kByte, "|u1"}, {c10::kChar, "|i1"},
    {c10::kShort, "<i2"}, {c10::kInt, "<i4"},    {c10::kLong, "<i8"}, {c10::kBool, "|b1"},
};

}  // namespace

Status WriteNpy(const std::string& path, const at::Tensor& tensor) {
  const char* descr = nullptr;
  for (const auto& t : kNpyTypes) {
    if (t.scalar == tensor.scalar_type()) descr = t.descr;
  }
  if (descr == nullptr) {
    return InvalidArgumentError(StrCat() << "cannot write " << path << ": dtype " << c10::toString(tensor.scalar_type())
                                         << " has no NumPy equivalent");
  }
  std::string shape = "(";
  for (int64_t d = 0; d < tensor.dim(); ++d) shape += std::to_string(tensor.size(d)) + ", ";
  if (tensor.dim() > 1) shape.resize(shape.size() - 2);
  if (tensor.dim() == 1) shape.resize(shape.size() - 1);  // "(n,)"
  shape += ")";
  std::string header = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Magic (6) + version (2) + header length (2) + header, padded to 64 bytes with '\n' last.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';

  const at::Tensor dense = tensor.cpu().contiguous();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return NotFoundError("cannot write " + path);
    out.write("\x93NUMPY\x01\x00", 8);
    const uint16_t len = static_cast<uint16_t>(header.size());
    const char len_bytes[2] = {static_cast<char>(len & 0xff), static_cast<char>(len >> 8)};
    out.write(len_bytes, 2);
    out.write(header.data(), header.size());
    out.write(static_cast<const char*>(dense.data_ptr()), dense.numel() * dense.element_size());
    if (!out) return DataLossError("short write to " + path);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return InternalError("cannot rename " + tmp);
  return OkStatus();
}

StatusOr<at::Tensor> ReadNpy(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError("cannot open " + path);
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, "\x93NUMPY", 6) != 0) {
    return DataLossError(path + " is not a .npy file");
  }
  const int major = static_cast<unsigned char>(magic[6]);
  uint32_t header_len = 0;
  unsigned char len_bytes[4] = {0, 0, 0, 0};
  const int len_size = major == 1 ? 2 : 4;
  if (major < 1 || major > 3 || !in.read(reinterpret_cast<char*>(len_bytes), len_size)) {
    return DataLossError(StrCat() << path << ": unsupported .npy version " << major);
  }
  for (int k = len_size - 1; k >= 0; --k) header_len = (header_len << 8) | len_bytes[k];
  std::string header(header_len, '\0');
  if (!in.read(header.data(), header_len)) return DataLossError(path + ": truncated header");

  static const std::regex kDescr("'descr':\\s*'([^']+)'");
  static const std::regex kFortran("'fortran_order':\\s*(True|False)");
  static const std::regex kShape("'shape':\\s*\\(([^)]*)\\)");
  std::smatch m;
  if (!std::regex_search(header, m, kDescr)) return DataLossError(path + ": header has no descr");
  const std::string descr = m[1];
  if (std::regex_search(header, m, kFortran) && m[1] == "True") {
    return UnimplementedError(path + ": Fortran-order arrays are not supported");
  }
  if (!std::regex_search(header, m, kShape)) return DataLossError(path + ": header has no shape");
  std::vector<int64_t> shape;
  std::stringstream dims(m[1].str());
  std::string item;
  while (std::getline(dims, item, ',')) {
    if (item.find_first_not_of(" ") == std::string::npos) continue;
    shape.push_back(std::stoll(item));
  }
  std::optional<c10::ScalarType> scalar;
  for (const auto& t : kNpyTypes) {
    // NumPy writes '|u1' or '<u1' depending on version; compare the kind and size.
    if (descr.substr(1) == std::string(t.descr).substr(1) && (descr[0] == '<' || descr[0] == '|' || descr[0] == '=')) {
      scalar = t.scalar;
    }
  }
  if (!scalar) return UnimplementedError(path + ": unsupported dtype '" + descr + "'");
  at::Tensor out = at::empty(shape, at::TensorOptions().dtype(*scalar));
  const size_t bytes = out.numel() * out.element_size();
  if (bytes > 0 && !in.read(static_cast<char*>(out.data_ptr()), bytes)) {
    return DataLossError(StrCat() << path << ": truncated data (expected " << bytes << " bytes)");
  }
  return out;
}

}  // namespace tbp
