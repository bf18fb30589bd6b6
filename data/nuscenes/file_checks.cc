#include "data/nuscenes/file_checks.h"

#include <filesystem>

#include "data/nuscenes/key_frames.h"

namespace tbp::nuscenes {
namespace fs = std::filesystem;

std::optional<std::string> RelativePathProblem(std::string_view filename) {
  if (filename.empty()) return std::string("empty filename");
  const fs::path p{std::string(filename)};
  if (p.is_absolute() || p.has_root_name() || p.has_root_directory()) {
    return std::string("absolute path; filenames must be relative to the dataroot");
  }
  int depth = 0;
  bool climbs = false;
  for (const auto& part : p) {
    if (part == "..") {
      climbs = true;
      if (--depth < 0) return std::string("path escapes the dataroot through '..'");
    } else if (part != "." && !part.empty()) {
      ++depth;
    }
  }
  if (climbs) return std::string("path has a '..' component; filenames must stay below the dataroot without one");
  return std::nullopt;
}

StatusOr<std::string> DataFilePath(const std::string& dataroot, std::string_view filename) {
  if (auto problem = RelativePathProblem(filename)) {
    return InvalidArgumentError(StrCat() << "filename '" << filename << "': " << *problem);
  }
  return (fs::path(dataroot) / std::string(filename)).string();
}

namespace {

// Reports a problem for `filename` of row `token`; returns nothing.
void CheckOne(const fs::path& root, const char* table, const std::string& token, std::string_view filename,
              bool must_be_non_empty, std::vector<Problem>* problems) {
  if (auto p = RelativePathProblem(filename)) {
    problems->push_back({table, token, "filename", StrCat() << *p << ": '" << filename << "'"});
    return;
  }
  const fs::path path = root / std::string(filename);
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::is_regular_file(st)) {
    problems->push_back({table, token, "filename", StrCat() << "file not found: " << path.string()});
    return;
  }
  if (must_be_non_empty && fs::file_size(path, ec) == 0) {
    problems->push_back({table, token, "filename", StrCat() << "empty file: " << path.string()});
  }
}

}  // namespace

void CheckFiles(const std::string& dataroot, const std::string& version, const Tables& t, const TableIndex& index,
                std::vector<Problem>* problems) {
  const fs::path root(dataroot);
  for (const Map& m : t.map) {
    CheckOne(root, "map", std::string(t.Str(m.token)), m.filename, false, problems);
  }
  for (const SampleData& sd : t.sample_data) {
    const Row cs = index.Find(Table::kCalibratedSensor, sd.calibrated_sensor_token);
    const Row sensor = cs == kNoRow ? kNoRow : index.Find(Table::kSensor, t.calibrated_sensor[cs].sensor_token);
    const bool camera = sensor != kNoRow && t.sensor[sensor].modality == "camera";
    CheckOne(root, "sample_data", std::string(t.Str(sd.token)), sd.filename, camera, problems);
  }
  std::error_code ec;
  for (const char* optional_table : {"lidarseg.json", "panoptic.json"}) {
    if (!fs::exists(root / version / optional_table, ec)) continue;
    for (const Category& c : t.category) {
      if (!c.has_index) {
        problems->push_back({"category", std::string(t.Str(c.token)), "index",
                             StrCat() << "required because " << optional_table << " exists"});
      }
    }
    break;
  }
}

}  // namespace tbp::nuscenes
