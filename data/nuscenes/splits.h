// Splits: which scenes a split name selects (docs/data.md).
//
// Contract:
//  - Standard splits mini_train, mini_val, train, val and test are the devkit's lists,
//    kept as the appendix's scene-number ranges (splits.cc) and expanded to names
//    "scene-NNNN" in file order of the ranges (ascending).
//  - Custom splits come from <dataroot>/<version>/splits.json, the devkit's format
//    {split_name: [scene names]}; a custom split replaces a standard one of the same name
//    (so `train`/`val` on a synthetic root mean its own scenes). A malformed file is an
//    error naming file:line:col, or the split whose value is not a list of strings.
//  - Scenes() of an unknown split is NotFound listing the known names. SplitSceneRows()
//    resolves names against a Database and fails, naming the missing scenes (up to 10)
//    and their count, when any scene of the split is not in the version.
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "data/nuscenes/database.h"

namespace tbp::nuscenes {

// Scene names of a standard split, or an empty vector for an unknown name.
std::vector<std::string> StandardSplitScenes(std::string_view split);
const std::vector<std::string>& StandardSplitNames();

class Splits {
 public:
  // The standard splits only.
  Splits() = default;
  // Standard splits plus <dataroot>/<version>/splits.json when that file exists.
  static StatusOr<Splits> Load(const std::string& dataroot, const std::string& version);

  std::vector<std::string> Names() const;  // sorted
  bool IsCustom(std::string_view split) const { return custom_.count(std::string(split)) > 0; }
  StatusOr<std::vector<std::string>> Scenes(std::string_view split) const;

 private:
  std::map<std::string, std::vector<std::string>> custom_;
};

StatusOr<std::vector<Row>> SplitSceneRows(const Database& db, const Splits& splits, std::string_view split);

}  // namespace tbp::nuscenes
