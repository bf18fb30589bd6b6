// StringPool and StringArena: compact string storage for the nuScenes tables.
//
// Contract:
//  - StringPool interns strings (tokens, small enums such as fileformat) and hands out a
//    dense uint32 id per distinct string; id 0 is always the empty string, so "" (the
//    format's "no link") compares as kEmptyToken. Intern is idempotent; Str(id) returns a
//    view that stays valid for the pool's lifetime, also after the pool is moved.
//  - StringArena copies strings that are not worth interning (filenames, descriptions)
//    into large blocks and returns stable views.
// Why: the trainval metadata holds ~2.6 M sample_data rows with six 32-character tokens
// each; a std::string per token (heap block + 32-byte header) would cost ~10x the bytes.
#pragma once

#include <cstdint>
#include <memory>
#include <string_view>
#include <unordered_map>
#include <vector>

namespace tbp::nuscenes {

using TokenId = uint32_t;
inline constexpr TokenId kEmptyToken = 0;

class StringArena {
 public:
  StringArena() = default;
  StringArena(StringArena&&) = default;
  StringArena& operator=(StringArena&&) = default;

  // Copies `s` into the arena; the returned view lives as long as the arena.
  std::string_view Add(std::string_view s);

 private:
  static constexpr size_t kBlockSize = 1 << 20;
  std::vector<std::unique_ptr<char[]>> blocks_;
  size_t used_ = kBlockSize;  // bytes used in blocks_.back(); "full" before the first block
};

class StringPool {
 public:
  StringPool();
  StringPool(StringPool&&) = default;
  StringPool& operator=(StringPool&&) = default;

  // The id of `s`, adding it if new.
  TokenId Intern(std::string_view s);
  // Sets *id to the id of `s` and returns true if `s` was ever interned.
  bool Find(std::string_view s, TokenId* id) const;
  std::string_view Str(TokenId id) const { return strings_[id]; }
  size_t size() const { return strings_.size(); }

 private:
  StringArena arena_;
  std::vector<std::string_view> strings_;
  std::unordered_map<std::string_view, TokenId> ids_;
};

}  // namespace tbp::nuscenes
