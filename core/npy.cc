#include "core/npy.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>

namespace tbp {
namespace {

struct NpyType {
  NpyDtype dtype;
  const char* descr;  // as written; read with any byte-order mark that means little endian
  const char* name;
  int64_t size;
};

constexpr NpyType kNpyTypes[] = {
    {NpyDtype::kFloat32, "<f4", "float32", 4}, {NpyDtype::kFloat64, "<f8", "float64", 8},
    {NpyDtype::kFloat16, "<f2", "float16", 2}, {NpyDtype::kUint8, "|u1", "uint8", 1},
    {NpyDtype::kInt8, "|i1", "int8", 1},       {NpyDtype::kInt16, "<i2", "int16", 2},
    {NpyDtype::kInt32, "<i4", "int32", 4},     {NpyDtype::kInt64, "<i8", "int64", 8},
    {NpyDtype::kBool, "|b1", "bool", 1},
};

const NpyType& TypeOf(NpyDtype dtype) {
  for (const auto& t : kNpyTypes) {
    if (t.dtype == dtype) return t;
  }
  return kNpyTypes[0];  // unreachable: every enumerator is in the table
}

// One dimension of the shape tuple, trimmed: decimal digits only, at most 18 of them.
bool ParseDim(const std::string& item, int64_t* dim) {
  if (item.empty() || item.size() > 18 || item.find_first_not_of("0123456789") != std::string::npos) return false;
  *dim = std::stoll(item);
  return true;
}

StatusOr<std::vector<int64_t>> ParseShape(const std::string& tuple, const std::string& path) {
  std::vector<int64_t> shape;
  size_t start = 0;
  while (start <= tuple.size()) {
    size_t comma = tuple.find(',', start);
    if (comma == std::string::npos) comma = tuple.size();
    std::string item = tuple.substr(start, comma - start);
    start = comma + 1;
    const size_t first = item.find_first_not_of(" \t");
    if (first == std::string::npos) continue;  // "(n,)" and "()"
    item = item.substr(first, item.find_last_not_of(" \t") - first + 1);
    int64_t dim = 0;
    if (!ParseDim(item, &dim)) {
      return DataLossError(StrCat() << path << ": shape (" << tuple << ") has a dimension '" << item
                                    << "' that is not a non-negative integer");
    }
    shape.push_back(dim);
  }
  return shape;
}

}  // namespace

int64_t NpyElementSize(NpyDtype dtype) { return TypeOf(dtype).size; }
const char* NpyDtypeName(NpyDtype dtype) { return TypeOf(dtype).name; }

int64_t NpyHeader::NumElements() const {
  for (int64_t d : shape) {
    if (d == 0) return 0;  // before any product: (huge, huge, 0) is empty, not an overflow
  }
  int64_t n = 1;
  for (int64_t d : shape) {
    if (__builtin_mul_overflow(n, d, &n)) return std::numeric_limits<int64_t>::max();
  }
  return n;
}

StatusOr<NpyHeader> ReadNpyHeader(std::istream& in, int64_t file_bytes, const std::string& path) {
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, "\x93NUMPY", 6) != 0) {
    return DataLossError(path + " is not a .npy file");
  }
  const int major = static_cast<unsigned char>(magic[6]);
  const int len_size = major == 1 ? 2 : 4;
  unsigned char len_bytes[4] = {0, 0, 0, 0};
  if (major < 1 || major > 3 || !in.read(reinterpret_cast<char*>(len_bytes), len_size)) {
    return DataLossError(StrCat() << path << ": unsupported .npy version " << major);
  }
  int64_t header_len = 0;
  for (int k = len_size - 1; k >= 0; --k) header_len = (header_len << 8) | len_bytes[k];
  const int64_t prefix = 8 + len_size;
  if (header_len > file_bytes - prefix) {
    return DataLossError(StrCat() << path << ": truncated header (" << header_len << " bytes announced, "
                                  << file_bytes - prefix << " in the file)");
  }
  std::string text(header_len, '\0');
  if (!in.read(text.data(), header_len)) return DataLossError(path + ": truncated header");

  static const std::regex kDescr("'descr':\\s*'([^']+)'");
  static const std::regex kFortran("'fortran_order':\\s*(True|False)");
  static const std::regex kShape("'shape':\\s*\\(([^)]*)\\)");
  std::smatch m;
  if (!std::regex_search(text, m, kDescr)) return DataLossError(path + ": header has no descr");
  const std::string descr = m[1];
  if (std::regex_search(text, m, kFortran) && m[1] == "True") {
    return UnimplementedError(path + ": Fortran-order arrays are not supported");
  }
  if (!std::regex_search(text, m, kShape)) return DataLossError(path + ": header has no shape");
  NpyHeader header;
  TBP_ASSIGN_OR_RETURN(header.shape, ParseShape(m[1].str(), path));
  bool known = false;
  for (const auto& t : kNpyTypes) {
    // NumPy writes '|u1' or '<u1' depending on version; compare the kind and size.
    if (descr.size() == 3 && descr.substr(1) == std::string(t.descr).substr(1) &&
        (descr[0] == '<' || descr[0] == '|' || descr[0] == '=')) {
      header.dtype = t.dtype;
      known = true;
    }
  }
  if (!known) return UnimplementedError(path + ": unsupported dtype '" + descr + "'");

  // The data must fit in what is left of the file; checked per dimension, so that the
  // product cannot overflow on the way.
  const int64_t data_bytes = file_bytes - prefix - header_len;
  int64_t bytes = NpyElementSize(header.dtype);
  bool fits = true;
  bool empty = false;
  for (int64_t d : header.shape) empty |= d == 0;
  for (int64_t d : header.shape) {
    if (empty || !fits) break;
    if (bytes > data_bytes / d) fits = false;
    bytes *= fits ? d : 1;
  }
  if (empty) bytes = 0;
  if (!fits || bytes > data_bytes) {
    std::string shape;
    for (int64_t d : header.shape) shape += (shape.empty() ? "" : ", ") + std::to_string(d);
    return DataLossError(StrCat() << path << ": truncated data (shape (" << shape << ") of "
                                  << NpyDtypeName(header.dtype) << " needs more than the " << data_bytes
                                  << " bytes after the header)");
  }
  return header;
}

StatusOr<NpyFile> OpenNpy(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) return InvalidArgumentError(path + " is a directory, not a .npy file");
  auto in = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!*in) return NotFoundError("cannot open " + path);
  in->seekg(0, std::ios::end);
  const int64_t file_bytes = in->tellg();
  in->seekg(0, std::ios::beg);
  if (file_bytes < 0) return DataLossError("cannot read " + path);
  NpyFile file;
  TBP_ASSIGN_OR_RETURN(file.header, ReadNpyHeader(*in, file_bytes, path));
  file.in = std::move(in);
  return file;
}

Status ReadNpyData(NpyFile* file, void* data, const std::string& path) {
  const int64_t bytes = file->header.NumBytes();
  if (bytes > 0 && !file->in->read(static_cast<char*>(data), bytes)) {
    return DataLossError(StrCat() << path << ": truncated data (expected " << bytes << " bytes)");
  }
  return OkStatus();
}

StatusOr<NpyArray> ReadNpyArray(const std::string& path) {
  TBP_ASSIGN_OR_RETURN(NpyFile file, OpenNpy(path));
  NpyArray array;
  array.header = file.header;
  array.bytes.resize(array.header.NumBytes());
  TBP_RETURN_IF_ERROR(ReadNpyData(&file, array.bytes.data(), path));
  return array;
}

Status WriteNpyArray(const std::string& path, const NpyHeader& array, const void* data) {
  std::string shape = "(";
  for (int64_t d : array.shape) shape += std::to_string(d) + ", ";
  if (array.shape.size() > 1) shape.resize(shape.size() - 2);
  if (array.shape.size() == 1) shape.resize(shape.size() - 1);  // "(n,)"
  shape += ")";
  std::string header =
      std::string("{'descr': '") + TypeOf(array.dtype).descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Magic (6) + version (2) + header length (2) + header, padded to 64 bytes with '\n' last.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header += '\n';

  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return NotFoundError("cannot write " + path);
    out.write("\x93NUMPY\x01\x00", 8);
    const auto len = static_cast<uint16_t>(header.size());
    const char len_bytes[2] = {static_cast<char>(len & 0xff), static_cast<char>(len >> 8)};
    out.write(len_bytes, 2);
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(static_cast<const char*>(data), array.NumBytes());
    out.flush();
    if (!out) {
      out.close();
      const int error = errno;
      std::remove(tmp.c_str());
      return DataLossError("short write to " + path + ": " + std::strerror(error ? error : EIO));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return InternalError("cannot rename " + tmp + " to " + path);
  }
  return OkStatus();
}

}  // namespace tbp
