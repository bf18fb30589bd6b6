#include "data/nuscenes/problem.h"

#include "core/status.h"

namespace tbp::nuscenes {

std::string Problem::ToString() const {
  std::string out = table;
  if (!token.empty()) out += " " + token;
  if (!field.empty()) out += " " + field;
  out += ": " + message;
  return out;
}

std::string FormatProblems(const std::vector<Problem>& problems, size_t max_lines) {
  std::string out;
  for (size_t i = 0; i < problems.size() && i < max_lines; ++i) {
    if (i > 0) out += "\n";
    out += problems[i].ToString();
  }
  if (problems.size() > max_lines) {
    out += StrCat() << "\n... and " << (problems.size() - max_lines) << " more";
  }
  return out;
}

}  // namespace tbp::nuscenes
