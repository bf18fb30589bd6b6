#include "eval/visualize/index_page.h"

#include <filesystem>
#include <sstream>

#include "core/shard_outputs.h"

namespace tbp::visualize {
namespace {

std::string Escaped(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

std::string IndexPageHtml(const std::string& title, const std::vector<IndexScene>& scenes) {
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" << Escaped(title)
    << "</title>\n<style>\n"
    << "body { font-family: sans-serif; margin: 1em; background: #fff; }\n"
    << "img, video { max-width: 100%; display: block; margin: 0.5em 0 1.5em; border: 1px solid #ccc; }\n"
    << "</style>\n</head>\n<body>\n<h1>" << Escaped(title) << "</h1>\n";
  for (const IndexScene& scene : scenes) {
    h << "<h2>" << Escaped(scene.name) << " (" << scene.pictures.size() << " samples)</h2>\n";
    if (!scene.video.empty()) {
      h << "<video controls loop muted src=\"" << Escaped(scene.video) << "\"></video>\n";
    }
    for (const std::string& picture : scene.pictures) {
      h << "<img loading=\"lazy\" alt=\"" << Escaped(picture) << "\" src=\"" << Escaped(picture) << "\">\n";
    }
  }
  h << "</body>\n</html>\n";
  return h.str();
}

Status WriteIndexPage(const std::string& folder, const std::string& title, const std::vector<IndexScene>& scenes) {
  return WriteFileAtomically((std::filesystem::path(folder) / "index.html").string(), IndexPageHtml(title, scenes));
}

}  // namespace tbp::visualize
