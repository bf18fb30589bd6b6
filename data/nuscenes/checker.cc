#include "data/nuscenes/checker.h"

#include "data/nuscenes/consistency_checks.h"
#include "data/nuscenes/file_checks.h"
#include "data/nuscenes/table_index.h"
#include "data/nuscenes/table_loader.h"

namespace tbp::nuscenes {

std::vector<Problem> CheckDataset(const std::string& dataroot, const std::string& version) {
  std::vector<Problem> problems;
  Tables tables;
  if (!LoadTables(dataroot, version, &tables, &problems)) return problems;
  TableIndex index;
  index.Build(tables, &problems);
  (void)CheckConsistency(tables, index, &problems);
  CheckFiles(dataroot, version, tables, index, &problems);
  return problems;
}

}  // namespace tbp::nuscenes
