// RecordReader: typed, forgiving access to the fields of one JSON table row.
//
// Contract: every accessor returns a value (a default when the field is missing or has the
// wrong type) and appends a Problem naming the table, the row's token (or "#<index>") and
// the field, so one bad field never hides the others. `null` inside a number array reads as
// NaN without a problem: that is how nlohmann-json (and so our writers) serialize NaN, and
// the quaternion/finite checks report it with better context.
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/nuscenes/problem.h"
#include "data/nuscenes/string_pool.h"

namespace tbp::nuscenes {

class RecordReader {
 public:
  // `record` must outlive the reader. Reports "row is not an object" if it is not one.
  RecordReader(const nlohmann::json& record, const char* table, size_t index, StringPool* pool, StringArena* text,
               std::vector<Problem>* problems);

  bool is_object() const { return record_.is_object(); }

  // Reads "token" (required, non-empty, a safe file name: at most 128 bytes, no "/", "\\",
  // control characters, "." or "..") and uses it to name later problems.
  TokenId Token();
  // A foreign key or prev/next: a string, "" allowed.
  TokenId Ref(const char* field);
  // A list of foreign keys; `present` (optional) says whether the key exists at all.
  std::vector<TokenId> RefList(const char* field, bool* present = nullptr);
  // Free text, stored in the arena. `interned` stores it in the pool instead (few values).
  std::string_view Text(const char* field, bool interned = false);
  int64_t Int(const char* field);
  bool Bool(const char* field);
  // A number array of exactly N elements.
  template <size_t N>
  std::array<double, N> Numbers(const char* field) {
    std::array<double, N> out{};
    ReadNumbers(field, out.data(), N);
    return out;
  }
  // camera_intrinsic: a 3x3 nested list, or [] (returns false, no problem) for non-cameras.
  bool Intrinsic(const char* field, std::array<double, 9>* out);
  // Whether the field exists (for optional fields such as category.index).
  bool Has(const char* field) const;

  void Report(const char* field, std::string message);

 private:
  const nlohmann::json* Get(const char* field);  // nullptr (and a problem) when missing
  void ReadNumbers(const char* field, double* out, size_t n);

  const nlohmann::json& record_;
  const char* table_;
  std::string name_;  // token or #index
  StringPool* pool_;
  StringArena* text_;
  std::vector<Problem>* problems_;
};

}  // namespace tbp::nuscenes
