// TableIndex: token -> row maps for the 13 tables.
//
// Contract: Build() indexes every row with a non-empty token; an empty token or a token
// that repeats within its table adds a Problem (the later row is the duplicate; lookups
// return the first row). Find returns kNoRow for kEmptyToken and for unknown tokens, so a
// dangling foreign key and "none" both read as kNoRow: callers that must tell them apart
// test the token against kEmptyToken first.
#pragma once

#include <array>
#include <unordered_map>
#include <vector>

#include "data/nuscenes/problem.h"
#include "data/nuscenes/tables.h"

namespace tbp::nuscenes {

class TableIndex {
 public:
  void Build(const Tables& tables, std::vector<Problem>* problems);

  Row Find(Table table, TokenId token) const {
    const auto& map = maps_[static_cast<int>(table)];
    auto it = map.find(token);
    return it == map.end() ? kNoRow : it->second;
  }

 private:
  std::array<std::unordered_map<TokenId, Row>, kNumTables> maps_;
};

}  // namespace tbp::nuscenes
