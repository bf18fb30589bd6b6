// index.html of a pictures folder: every scene's video (when written) and its samples' PNGs,
// in scene order, with file names relative to the folder, so the page opens anywhere the
// folder is copied (a browser on a laptop, a CI artifact viewer).
#pragma once

#include <string>
#include <vector>

#include "core/status.h"

namespace tbp::visualize {

struct IndexScene {
  std::string name;
  std::string video;                  // file name in the folder; empty when none was written
  std::vector<std::string> pictures;  // file names in the folder, in sample order
};

std::string IndexPageHtml(const std::string& title, const std::vector<IndexScene>& scenes);
// Writes folder/index.html (atomically).
Status WriteIndexPage(const std::string& folder, const std::string& title, const std::vector<IndexScene>& scenes);

}  // namespace tbp::visualize
