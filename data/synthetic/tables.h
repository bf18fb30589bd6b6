// NuScenesTables: the 13 nuScenes tables of one dataset, in memory, and their writer.
//
// Contract: Add(table, record) appends a record (an ordered JSON object, fields in the order
// of the nuScenes schema) to one of the 13 tables named in kTableNames; WriteAll()
// writes each as `<table_root>/<table>.json`, a JSON array (indented, identical bytes for
// identical contents). AddStaticTables() fills the tables that are the same in every nuScenes
// release: category (the 23 v1.0 names, no `index` since no lidarseg is written), attribute
// (the 8 names), visibility (tokens "1".."4") and sensor (6 cameras + LIDAR_TOP).
// CategoryToken / AttributeToken / SensorToken give the tokens those records got.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/status.h"
#include "data/synthetic/tokens.h"

namespace tbp::synthetic {

extern const char* const kTableNames[13];

class NuScenesTables {
 public:
  explicit NuScenesTables(const TokenFactory& tokens) : tokens_(tokens) {}

  void AddStaticTables(const std::vector<std::string>& sensor_channels);
  void Add(const std::string& table, nlohmann::ordered_json record);
  const nlohmann::ordered_json& Table(const std::string& table) const;

  std::string CategoryToken(const std::string& name) const;
  std::string AttributeToken(const std::string& name) const;
  std::string SensorToken(const std::string& channel) const;

  Status WriteAll(const std::string& table_root) const;

 private:
  const TokenFactory& tokens_;
  std::map<std::string, nlohmann::ordered_json> tables_;
};

// Writes `doc` to `path` (indent 1, trailing newline); the error names the file.
Status WriteJsonFile(const std::string& path, const nlohmann::ordered_json& doc);

}  // namespace tbp::synthetic
