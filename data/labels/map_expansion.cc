#include "data/labels/map_expansion.h"

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include <fstream>
#include <unordered_map>

#include "data/labels/ego_motion.h"
#include "geometry/rigid.h"

namespace tbp::labels {
namespace {

using json = nlohmann::json;

StatusOr<MapPolygon> ResolvePolygon(const std::string& token,
                                    const std::unordered_map<std::string, const json*>& polygons,
                                    const std::unordered_map<std::string, Eigen::Vector2d>& nodes,
                                    const std::string& file) {
  auto it = polygons.find(token);
  if (it == polygons.end()) return NotFoundError(file + ": polygon '" + token + "' does not exist");
  auto resolve = [&](const json& tokens, std::vector<Eigen::Vector2d>* out) -> Status {
    for (const auto& t : tokens) {
      auto n = nodes.find(t.get<std::string>());
      if (n == nodes.end()) {
        return NotFoundError(file + ": polygon '" + token + "' uses missing node '" + t.get<std::string>() + "'");
      }
      out->push_back(n->second);
    }
    return OkStatus();
  };
  MapPolygon polygon;
  TBP_RETURN_IF_ERROR(resolve(it->second->at("exterior_node_tokens"), &polygon.exterior));
  for (const auto& hole : it->second->value("holes", json::array())) {
    polygon.holes.emplace_back();
    TBP_RETURN_IF_ERROR(resolve(hole.at("node_tokens"), &polygon.holes.back()));
  }
  return polygon;
}

}  // namespace

StatusOr<MapLayers> LoadMapExpansion(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFoundError("cannot open map expansion " + path);
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    return InvalidArgumentError(path + ": " + e.what());
  }
  MapLayers layers;
  try {
    std::unordered_map<std::string, Eigen::Vector2d> nodes;
    for (const auto& n : doc.at("node")) nodes[n.at("token")] = {n.at("x").get<double>(), n.at("y").get<double>()};
    std::unordered_map<std::string, const json*> polygons;
    for (const auto& p : doc.at("polygon")) polygons[p.at("token")] = &p;
    for (const auto& area : doc.at("drivable_area")) {
      for (const auto& token : area.at("polygon_tokens")) {
        TBP_ASSIGN_OR_RETURN(MapPolygon polygon, ResolvePolygon(token, polygons, nodes, path));
        layers.drivable_area.push_back(std::move(polygon));
      }
    }
    for (const auto& lane : doc.at("lane")) {
      TBP_ASSIGN_OR_RETURN(MapPolygon polygon, ResolvePolygon(lane.at("polygon_token"), polygons, nodes, path));
      layers.lane.push_back(std::move(polygon));
    }
  } catch (const json::exception& e) {
    return InvalidArgumentError(path + ": malformed map expansion: " + e.what());
  }
  return layers;
}

LabelArray<uint8_t> RasterizeMap(const MapLayers& map, const Eigen::Matrix4d& ego_pose, const geometry::BevGrid& grid) {
  const Eigen::Matrix4d global_to_bev = geometry::YawOnly(ego_pose).inverse();
  auto to_pixels = [&](const std::vector<Eigen::Vector2d>& ring) {
    std::vector<cv::Point> points;
    for (const auto& p : ring) {
      const Eigen::Vector4d e = global_to_bev * Eigen::Vector4d(p.x(), p.y(), 0, 1);
      points.emplace_back(static_cast<int>(grid.y.Lattice(e.y())), static_cast<int>(grid.x.Lattice(e.x())));
    }
    return points;
  };
  LabelArray<uint8_t> out;
  out.shape = {2, grid.rows(), grid.cols()};
  out.values.assign(2 * static_cast<size_t>(grid.rows()) * grid.cols(), 0);
  const std::vector<MapPolygon>* layers[2] = {&map.drivable_area, &map.lane};
  for (int c = 0; c < 2; ++c) {
    cv::Mat mask(grid.rows(), grid.cols(), CV_8U, out.values.data() + c * out.values.size() / 2);
    for (const MapPolygon& polygon : *layers[c]) {
      cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{to_pixels(polygon.exterior)}, cv::Scalar(1));
      for (const auto& hole : polygon.holes) {
        cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{to_pixels(hole)}, cv::Scalar(0));
      }
    }
  }
  return out;
}

}  // namespace tbp::labels
