// Problem: one finding of the format checker (or of the loader's validation).
//
// Contract: `table` is a table name ("sample_data") or a file name for problems that
// belong to no table ("splits.json"); `token` is the offending row's token, "#<n>" (the
// row's 0-based position in its file) when the row has no usable token, or "" for
// table-level problems; `field` is the JSON field ("" when the whole row or file is
// meant); `message` says what is wrong and, where it helps, what was expected.
#pragma once

#include <string>
#include <vector>

namespace tbp::nuscenes {

struct Problem {
  std::string table;
  std::string token;
  std::string field;
  std::string message;

  // "sample_data 3fa2... filename: file not found: /data/samples/..." (empty parts left out).
  std::string ToString() const;
};

// Every problem on its own line, at most `max_lines` of them, then "... and N more".
std::string FormatProblems(const std::vector<Problem>& problems, size_t max_lines);

}  // namespace tbp::nuscenes
