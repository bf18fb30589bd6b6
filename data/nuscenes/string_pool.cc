#include "data/nuscenes/string_pool.h"

#include <cstring>

namespace tbp::nuscenes {

std::string_view StringArena::Add(std::string_view s) {
  if (s.empty()) return {};
  if (s.size() > kBlockSize / 4) {
    // Big strings get their own block so they do not waste the tail of a shared one; the
    // shared block stays current (inserted before it).
    auto block = std::make_unique<char[]>(s.size());
    std::memcpy(block.get(), s.data(), s.size());
    std::string_view view(block.get(), s.size());
    blocks_.insert(blocks_.empty() ? blocks_.end() : blocks_.end() - 1, std::move(block));
    return view;
  }
  if (used_ + s.size() > kBlockSize) {
    blocks_.push_back(std::make_unique<char[]>(kBlockSize));
    used_ = 0;
  }
  char* dst = blocks_.back().get() + used_;
  std::memcpy(dst, s.data(), s.size());
  used_ += s.size();
  return {dst, s.size()};
}

StringPool::StringPool() {
  strings_.push_back(std::string_view());
  ids_.emplace(std::string_view(), kEmptyToken);
}

TokenId StringPool::Intern(std::string_view s) {
  auto it = ids_.find(s);
  if (it != ids_.end()) return it->second;
  std::string_view stored = arena_.Add(s);
  const auto id = static_cast<TokenId>(strings_.size());
  strings_.push_back(stored);
  ids_.emplace(stored, id);
  return id;
}

bool StringPool::Find(std::string_view s, TokenId* id) const {
  auto it = ids_.find(s);
  if (it == ids_.end()) return false;
  *id = it->second;
  return true;
}

}  // namespace tbp::nuscenes
