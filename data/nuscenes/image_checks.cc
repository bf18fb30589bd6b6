#include "data/nuscenes/image_checks.h"

#include <atomic>
#include <filesystem>
#include <optional>
#include <thread>

#include "data/images/image_file.h"
#include "data/nuscenes/file_checks.h"

namespace tbp::nuscenes {

std::vector<size_t> CameraImageRows(const Tables& t, const TableIndex& index) {
  std::vector<size_t> rows;
  for (size_t i = 0; i < t.sample_data.size(); ++i) {
    const Row cs = index.Find(Table::kCalibratedSensor, t.sample_data[i].calibrated_sensor_token);
    const Row sensor = cs == kNoRow ? kNoRow : index.Find(Table::kSensor, t.calibrated_sensor[cs].sensor_token);
    if (sensor != kNoRow && t.sensor[sensor].modality == "camera") rows.push_back(i);
  }
  return rows;
}

void CheckImages(const std::string& dataroot, const Tables& t, const std::vector<size_t>& rows, int threads,
                 const std::function<void(bool failed)>& on_image, std::vector<Problem>* problems) {
  std::vector<std::optional<Problem>> found(rows.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t k; (k = next++) < rows.size();) {
      const SampleData& sd = t.sample_data[rows[k]];
      const StatusOr<std::string> path = DataFilePath(dataroot, sd.filename);
      std::error_code ec;
      // CheckFiles reports these already.
      if (path.ok() && std::filesystem::is_regular_file(*path, ec) && std::filesystem::file_size(*path, ec) > 0) {
        const auto image = images::ReadCameraImage(*path);
        if (!image.ok())
          found[k] = Problem{"sample_data", std::string(t.Str(sd.token)), "filename", image.status().message()};
      }
      if (on_image) on_image(found[k].has_value());
    }
  };
  const int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::thread> pool;
  for (int i = 1; i < n; ++i) pool.emplace_back(work);
  work();
  for (std::thread& thread : pool) thread.join();
  for (auto& p : found) {
    if (p) problems->push_back(std::move(*p));
  }
}

}  // namespace tbp::nuscenes
