#include "data/synthetic/map_writer.h"

#include <cmath>

#include <opencv2/imgcodecs.hpp>

#include "data/synthetic/rng.h"

namespace tbp::synthetic {

using Json = nlohmann::ordered_json;

Status WriteMapMask(const RoadNetwork& net, const std::string& png_path) {
  const int size = static_cast<int>(std::ceil(net.CanvasSize() / kMapResolution));
  cv::Mat mask(size, size, CV_8UC1);
  for (int r = 0; r < size; ++r) {
    uint8_t* row = mask.ptr<uint8_t>(r);
    const double y = (size - r - 0.5) * kMapResolution;  // bottom-left origin
    for (int c = 0; c < size; ++c) {
      row[c] = net.IsDrivable((c + 0.5) * kMapResolution, y) ? 255 : 0;
    }
  }
  try {
    if (!cv::imwrite(png_path, mask, {cv::IMWRITE_PNG_COMPRESSION, 6})) {
      return NotFoundError(StrCat() << "cannot write map mask " << png_path);
    }
  } catch (const cv::Exception& e) {
    return InternalError(StrCat() << "writing map mask " << png_path << ": " << e.what());
  }
  return OkStatus();
}

namespace {

// Accumulates the geometric layers and hands out their tokens.
class MapBuilder {
 public:
  MapBuilder(const TokenFactory& tokens, uint64_t salt) : tokens_(tokens), salt_(salt) {}

  std::string Token(const char* kind) { return tokens_.Make(kind, salt_, counter_++); }

  std::string Node(const Vec2& p) {
    const std::string t = Token("map_node");
    nodes.push_back({{"token", t}, {"x", p.x()}, {"y", p.y()}});
    return t;
  }
  // A line through two fresh nodes; returns the line token and the node tokens.
  std::string Line(const Vec2& a, const Vec2& b, std::vector<std::string>* node_tokens = nullptr) {
    const std::vector<std::string> n = {Node(a), Node(b)};
    if (node_tokens) *node_tokens = n;
    const std::string t = Token("map_line");
    lines.push_back({{"token", t}, {"node_tokens", n}});
    return t;
  }
  std::string Polygon(const std::vector<Vec2>& exterior, const std::vector<std::vector<Vec2>>& holes = {}) {
    Json ext = Json::array();
    for (const Vec2& p : exterior) ext.push_back(Node(p));
    Json hs = Json::array();
    for (const auto& h : holes) {
      Json ns = Json::array();
      for (const Vec2& p : h) ns.push_back(Node(p));
      hs.push_back({{"node_tokens", ns}});
    }
    const std::string t = Token("map_polygon");
    polygons.push_back({{"token", t}, {"exterior_node_tokens", ext}, {"holes", hs}});
    return t;
  }
  // Rectangle spanning `along` [a0, a1] from `origin` in direction `u`, and [c0, c1] across
  // (along `n`).
  std::string Rect(const Vec2& origin, const Vec2& u, const Vec2& n, double a0, double a1, double c0, double c1) {
    return Polygon(
        {origin + u * a0 + n * c0, origin + u * a1 + n * c0, origin + u * a1 + n * c1, origin + u * a0 + n * c1});
  }

  Json nodes = Json::array(), lines = Json::array(), polygons = Json::array();

 private:
  const TokenFactory& tokens_;
  uint64_t salt_;
  uint64_t counter_ = 0;
};

std::vector<Vec2> Square(double x0, double y0, double x1, double y1) {
  return {Vec2(x0, y0), Vec2(x1, y0), Vec2(x1, y1), Vec2(x0, y1)};
}

// Short names for the road's cross-section, so the corner arithmetic below stays readable.
constexpr double H = RoadNetwork::kHalfRoad, L = RoadNetwork::kLaneWidth;

// The layers that the steps of BuildMapExpansion fill (nodes, lines and polygons are the
// MapBuilder's).
struct MapLayers {
  Json drivable_area = Json::array(), road_segment = Json::array(), ped_crossing = Json::array();
  Json walkway = Json::array(), road_divider = Json::array(), stop_line = Json::array();
  Json lane = Json::array(), lane_divider = Json::array(), connectivity = Json::object();
};

// Drivable area: the outer road rectangle with the blocks cut out; returns its token.
std::string AddDrivableArea(const RoadNetwork& net, MapBuilder& b, MapLayers& layers) {
  const int g = net.grid();
  const double lo = net.AxisX(0), hi = net.AxisX(g - 1);
  std::vector<std::vector<Vec2>> holes;
  for (int j = 0; j + 1 < g; ++j) {
    for (int i = 0; i + 1 < g; ++i) {
      holes.push_back(Square(net.AxisX(i) + H, net.AxisY(j) + H, net.AxisX(i + 1) - H, net.AxisY(j + 1) - H));
    }
  }
  const std::string drivable = b.Token("map_drivable_area");
  layers.drivable_area.push_back(
      {{"token", drivable},
       {"polygon_tokens", Json::array({b.Polygon(Square(lo - H, lo - H, hi + H, hi + H), holes)})}});
  return drivable;
}

// One road segment per intersection square.
void AddIntersectionSegments(const RoadNetwork& net, const std::string& drivable, MapBuilder& b, MapLayers& layers) {
  for (int n = 0; n < net.NumNodes(); ++n) {
    const Vec2 c = net.NodePos(n);
    const std::string t = b.Token("map_road_segment");
    layers.road_segment.push_back({{"token", t},
                                   {"polygon_token", b.Polygon(Square(c.x() - H, c.y() - H, c.x() + H, c.y() + H))},
                                   {"is_intersection", true},
                                   {"drivable_area_token", drivable}});
  }
}

// The road between the two nodes of `lane`: its segment, its centre divider, a walkway on each
// side and a crosswalk at each end.
void AddRoad(const RoadNetwork& net, const Lane& lane, const std::string& drivable, MapBuilder& b, MapLayers& layers) {
  const Vec2 a = net.NodePos(lane.from_node), e = net.NodePos(lane.to_node);
  const Vec2 u = lane.dir, n(-u.y(), u.x());
  const double len = (e - a).norm();
  const std::string seg = b.Token("map_road_segment");
  layers.road_segment.push_back({{"token", seg},
                                 {"polygon_token", b.Rect(a, u, n, H, len - H, -H, H)},
                                 {"is_intersection", false},
                                 {"drivable_area_token", drivable}});
  layers.road_divider.push_back(
      {{"token", b.Token("map_road_divider")},
       {"line_token", b.Line(a + u * (RoadNetwork::kStopLine + 0.4), e - u * (RoadNetwork::kStopLine + 0.4))},
       {"road_segment_token", seg}});
  for (double s : {-1.0, 1.0}) {
    layers.walkway.push_back(
        {{"token", b.Token("map_walkway")},
         {"polygon_token", b.Rect(a, u, n, H, len - H, s * H, s * (H + RoadNetwork::kSidewalkWidth))}});
  }
  // Crosswalks at both ends of this road.
  for (const auto& [origin, dir] : {std::pair<Vec2, Vec2>{a, u}, {e, Vec2(-u)}}) {
    const Vec2 across(-dir.y(), dir.x());
    layers.ped_crossing.push_back(
        {{"token", b.Token("map_ped_crossing")},
         {"polygon_token", b.Rect(origin, dir, across, RoadNetwork::kCrosswalkNear, RoadNetwork::kCrosswalkFar, -L, L)},
         {"road_segment_token", seg}});
  }
}

// The stop line of `lane` before the node it ends at, across the lane (`out`: towards the curb).
void AddStopLine(const RoadNetwork& net, const Lane& lane, const Vec2& out, MapBuilder& b, MapLayers& layers) {
  const Vec2 node = net.NodePos(lane.to_node);
  const Vec2 back = -lane.dir;
  layers.stop_line.push_back(
      {{"token", b.Token("map_stop_line")},
       {"polygon_token", b.Rect(node, back, out, RoadNetwork::kStopLine, RoadNetwork::kStopLine + 0.4, 0, L)},
       {"stop_line_type", "TRAFFIC_LIGHT"},
       {"ped_crossing_tokens", Json::array()},
       {"traffic_light_tokens", Json::array()},
       {"road_block_token", ""}});
}

// Lane li (whose token is `token`): its polygon, its edge lines and dividers, and a stop line
// where there are lights.
void AddLane(const RoadNetwork& net, size_t li, const std::string& token, MapBuilder& b, MapLayers& layers) {
  const double side = net.right_hand() ? 1.0 : -1.0;
  const Lane& lane = net.lanes()[li];
  const Vec2 out = side * lane.right;  // towards the curb
  const Vec2 axis0 = lane.start - out * (L / 2), axis1 = lane.end - out * (L / 2);
  const Vec2 edge0 = lane.start + out * (L / 2), edge1 = lane.end + out * (L / 2);
  std::vector<std::string> axis_nodes, edge_nodes;
  const std::string from_edge = b.Line(axis0, edge0);
  const std::string to_edge = b.Line(axis1, edge1);
  const std::string edge_line = b.Line(edge0, edge1, &edge_nodes);
  b.Line(axis0, axis1, &axis_nodes);
  Json centre_segs = Json::array(), edge_segs = Json::array();
  for (const auto& t : axis_nodes) centre_segs.push_back({{"node_token", t}, {"segment_type", "DOUBLE_SOLID_YELLOW"}});
  for (const auto& t : edge_nodes) edge_segs.push_back({{"node_token", t}, {"segment_type", "SINGLE_SOLID_WHITE"}});
  // The axis is on the driver's left in right-hand traffic, on the right otherwise.
  layers.lane.push_back({{"token", token},
                         {"polygon_token", b.Polygon({axis0, axis1, edge1, edge0})},
                         {"lane_type", "CAR"},
                         {"from_edge_line_token", from_edge},
                         {"to_edge_line_token", to_edge},
                         {"left_lane_divider_segments", net.right_hand() ? centre_segs : edge_segs},
                         {"right_lane_divider_segments", net.right_hand() ? edge_segs : centre_segs}});
  layers.lane_divider.push_back(
      {{"token", b.Token("map_lane_divider")}, {"line_token", edge_line}, {"lane_divider_segments", edge_segs}});
  if (net.NodeDegree(lane.to_node) >= 3) AddStopLine(net, lane, out, b, layers);
}

// Lane -> the lanes reachable through the intersections at its ends, U-turns excluded.
void AddConnectivity(const RoadNetwork& net, const std::vector<std::string>& lane_tokens, MapLayers& layers) {
  for (size_t li = 0; li < net.lanes().size(); ++li) {
    const Lane& lane = net.lanes()[li];
    Json incoming = Json::array(), outgoing = Json::array();
    for (int k : net.IncomingLanes(lane.from_node)) {
      if (net.lanes()[k].from_node != lane.to_node) incoming.push_back(lane_tokens[k]);
    }
    for (int k : net.OutgoingLanes(lane.to_node)) {
      if (net.lanes()[k].to_node != lane.from_node) outgoing.push_back(lane_tokens[k]);
    }
    layers.connectivity[lane_tokens[li]] = {{"incoming", incoming}, {"outgoing", outgoing}};
  }
}

// The document: every layer key the devkit's NuScenesMap reads, in a fixed order, empty where
// this world has nothing of that kind.
Json AssembleDocument(const RoadNetwork& net, MapBuilder& b, MapLayers& layers) {
  Json doc;
  doc["version"] = "1.3";
  doc["canvas_edge"] = {net.CanvasSize(), net.CanvasSize()};
  doc["node"] = std::move(b.nodes);
  doc["line"] = std::move(b.lines);
  doc["polygon"] = std::move(b.polygons);
  doc["drivable_area"] = std::move(layers.drivable_area);
  doc["road_segment"] = std::move(layers.road_segment);
  doc["road_block"] = Json::array();
  doc["lane"] = std::move(layers.lane);
  doc["ped_crossing"] = std::move(layers.ped_crossing);
  doc["walkway"] = std::move(layers.walkway);
  doc["stop_line"] = std::move(layers.stop_line);
  doc["carpark_area"] = Json::array();
  doc["road_divider"] = std::move(layers.road_divider);
  doc["lane_divider"] = std::move(layers.lane_divider);
  doc["traffic_light"] = Json::array();
  doc["lane_connector"] = Json::array();
  doc["arcline_path_3"] = Json::object();
  doc["connectivity"] = std::move(layers.connectivity);
  return doc;
}

}  // namespace

Json BuildMapExpansion(const RoadNetwork& net, const std::string& location, const TokenFactory& tokens) {
  // Tokens come from one counter, so the steps must run in this order.
  MapBuilder b(tokens, HashString(location));
  MapLayers layers;
  const std::string drivable = AddDrivableArea(net, b, layers);
  // Intersection squares, then one segment per road between neighbouring nodes.
  AddIntersectionSegments(net, drivable, b, layers);
  for (const Lane& lane : net.lanes()) {
    if (lane.from_node > lane.to_node) continue;  // one segment per undirected road
    AddRoad(net, lane, drivable, b, layers);
  }
  // Every lane's token first, then each lane's records; connectivity links the tokens.
  std::vector<std::string> lane_tokens;
  for (size_t li = 0; li < net.lanes().size(); ++li) lane_tokens.push_back(b.Token("map_lane"));
  for (size_t li = 0; li < net.lanes().size(); ++li) AddLane(net, li, lane_tokens[li], b, layers);
  AddConnectivity(net, lane_tokens, layers);
  return AssembleDocument(net, b, layers);
}

}  // namespace tbp::synthetic
