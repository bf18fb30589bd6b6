#include "data/images/image_file.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace tbp::images {

StatusOr<cv::Mat> ReadCameraImage(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return NotFoundError("camera image " + path + " does not exist");
  std::ifstream in(path, std::ios::binary);
  std::vector<uchar> bytes((std::istreambuf_iterator<char>(in)), {});
  if (!in.good() && !in.eof()) return DataLossError("camera image " + path + " cannot be read");
  if (bytes.empty()) return DataLossError("camera image " + path + " is empty (0 bytes)");
  const bool jpeg = bytes.size() >= 2 && bytes[0] == 0xFF && bytes[1] == 0xD8;
  if (jpeg && (bytes.size() < 4 || bytes[bytes.size() - 2] != 0xFF || bytes.back() != 0xD9)) {
    return DataLossError("camera image " + path + " is truncated (no JPEG end marker)");
  }
  cv::Mat image;
  try {
    image = cv::imdecode(bytes, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return DataLossError("camera image " + path + " cannot be decoded: " + e.what());
  }
  if (image.empty()) return DataLossError("camera image " + path + " cannot be decoded");
  return image;
}

}  // namespace tbp::images
