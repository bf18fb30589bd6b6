// Reading nuScenes JSON files without holding a whole table's DOM in memory.
//
// Contract:
//  - ForEachRecord streams a file whose top level is a JSON array and calls `on_record`
//    once per element (usually an object; the callee decides what to do with others) with
//    its 0-based position. Each element's DOM is discarded right after the call, so the
//    peak memory is one record, not the file (sample_data.json of trainval is ~900 MB).
//  - Errors: NotFound "<path>: no such file"; InvalidArgument "<path>:<line>:<col>: <reason>"
//    for malformed JSON (line and column 1-based, computed from the parser's byte offset:
//    the last character it read, i.e. the end of an unexpected token),
//    or "<path>: expected a JSON array ..." when the top level is not an array.
//  - ReadJsonDocument parses a small file (splits.json) whole, with the same errors.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "core/status.h"

namespace tbp::nuscenes {

Status ForEachRecord(const std::string& path,
                     const std::function<void(const nlohmann::json& record, size_t index)>& on_record);

StatusOr<nlohmann::json> ReadJsonDocument(const std::string& path);

// 1-based line and column of the byte at 1-based offset `byte` of `path` (the convention of
// nlohmann::json::parse_error::byte). Returns {0, 0} if the file cannot be read.
struct LineColumn {
  size_t line = 0;
  size_t column = 0;
};
LineColumn LineColumnAt(const std::string& path, size_t byte);

}  // namespace tbp::nuscenes
