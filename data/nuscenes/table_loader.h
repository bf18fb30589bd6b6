// Loading the 13 tables of `<dataroot>/<version>/` into typed rows.
//
// Contract: LoadTables parses table by table (one record's DOM at a time, json_reader.h)
// and never stops at the first problem: a missing table file, malformed JSON
// ("<path>:<line>:<col>: reason"), a row that is not an object or a field of the wrong type
// each add a Problem (table, token or "#<index>", field) and loading goes on with the
// other tables and rows. Rows with bad fields are kept with default values, so later
// checks may report follow-up problems for them. A missing version folder is one problem.
// Nothing beyond types is checked here (consistency_checks.h does that).
#pragma once

#include <string>
#include <vector>

#include "data/nuscenes/problem.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

// Returns false (after one problem) when the version folder does not exist.
bool LoadTables(const std::string& dataroot, const std::string& version, Tables* tables,
                std::vector<Problem>* problems);

// `<dataroot>/<version>/<table>.json`.
std::string TablePath(const std::string& dataroot, const std::string& version, Table table);

}  // namespace tbp::nuscenes
