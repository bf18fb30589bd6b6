#include "data/nuscenes/json_reader.h"

#include <filesystem>
#include <fstream>

namespace tbp::nuscenes {
namespace {

using json = nlohmann::json;

// nlohmann's message is "[json.exception.parse_error.101] parse error at line L, column C:
// <reason>"; keep only the reason, since we print our own position.
std::string ParseReason(const std::string& what) {
  const size_t column = what.find("column ");
  if (column != std::string::npos) {
    const size_t colon = what.find(": ", column);
    if (colon != std::string::npos) return what.substr(colon + 2);
  }
  const size_t bracket = what.find("] ");
  return bracket == std::string::npos ? what : what.substr(bracket + 2);
}

Status OpenError(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return NotFoundError(StrCat() << path << ": no such file");
  return NotFoundError(StrCat() << path << ": cannot be opened");
}

Status ParseErrorStatus(const std::string& path, const json::parse_error& e) {
  const LineColumn at = LineColumnAt(path, e.byte);
  return InvalidArgumentError(StrCat() << path << ":" << at.line << ":" << at.column << ": " << ParseReason(e.what()));
}

}  // namespace

LineColumn LineColumnAt(const std::string& path, size_t byte) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  LineColumn at{1, 1};
  // Count up to the byte before the offending one; the offending byte's column is then
  // one past the last counted byte of its line.
  char c;
  for (size_t i = 1; i < byte && in.get(c); ++i) {
    if (c == '\n') {
      ++at.line;
      at.column = 1;
    } else {
      ++at.column;
    }
  }
  return at;
}

Status ForEachRecord(const std::string& path, const std::function<void(const json& record, size_t index)>& on_record) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return OpenError(path);
  bool top_is_array = false;
  size_t index = 0;
  // Depth 1 is an element of the top-level array: hand it over and discard it (returning
  // false from the callback drops the value from the DOM being built).
  auto callback = [&](int depth, json::parse_event_t event, json& parsed) {
    if (depth == 0 && event == json::parse_event_t::array_start) top_is_array = true;
    if (depth != 1 || !top_is_array) return true;
    if (event == json::parse_event_t::object_end || event == json::parse_event_t::array_end ||
        event == json::parse_event_t::value) {
      on_record(parsed, index++);
      return false;
    }
    return true;
  };
  json top;
  try {
    top = json::parse(in, callback);
  } catch (const json::parse_error& e) {
    return ParseErrorStatus(path, e);
  } catch (const json::exception& e) {
    // e.g. out_of_range.406 for 1e999: no byte offset is given.
    return InvalidArgumentError(StrCat() << path << ": " << ParseReason(e.what()));
  }
  if (!top_is_array) {
    return InvalidArgumentError(StrCat() << path << ": expected a JSON array of records, got " << top.type_name());
  }
  return OkStatus();
}

StatusOr<json> ReadJsonDocument(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return OpenError(path);
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    return ParseErrorStatus(path, e);
  } catch (const json::exception& e) {
    return InvalidArgumentError(StrCat() << path << ": " << ParseReason(e.what()));
  }
}

}  // namespace tbp::nuscenes
