#include "data/synthetic/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include <opencv2/imgproc.hpp>

namespace tbp::synthetic {
namespace {

// Faces of Box3::Corners() in cyclic order (bit 0 = front, bit 1 = left, bit 2 = top).
enum FaceKind { kFront = 0, kBack, kLeft, kRight, kTop, kBottom };
struct Face {
  int idx[4];
  Vec3 normal_local;
};
const Face kFaces[6] = {
    {{1, 3, 7, 5}, Vec3(1, 0, 0)},  {{0, 2, 6, 4}, Vec3(-1, 0, 0)}, {{2, 3, 7, 6}, Vec3(0, 1, 0)},
    {{0, 1, 5, 4}, Vec3(0, -1, 0)}, {{4, 5, 7, 6}, Vec3(0, 0, 1)},  {{0, 1, 3, 2}, Vec3(0, 0, -1)},
};

const cv::Vec3b kGlass(70, 58, 48);
const cv::Vec3b kDark(38, 38, 40);
const cv::Vec3b kTrousers(75, 55, 45);
const cv::Vec3b kSkin(120, 150, 195);
const cv::Vec3b kWhite(232, 232, 232);
const cv::Vec3b kRed(40, 40, 200);

// The surface colour at relative height h (0 = bottom, 1 = top) of face `face` of a body.
cv::Vec3b DetailColor(BodyStyle style, int face, double h, const cv::Vec3b& body) {
  const bool side = face < kTop;
  switch (style) {
    case BodyStyle::kCar:
      if (!side) return body;
      if (h < 0.2) return kDark;
      if (h > 0.58 && h < 0.93) return kGlass;
      return body;
    case BodyStyle::kTruck:
      if (!side) return body;
      if (h < 0.15) return kDark;
      if (face == kFront && h > 0.55 && h < 0.85) return kGlass;
      return body;
    case BodyStyle::kBus:
      if (!side) return body;
      if (h < 0.1) return kDark;
      if (face == kFront ? (h > 0.35 && h < 0.9) : (h > 0.45 && h < 0.85)) return kGlass;
      return body;
    case BodyStyle::kCycle: return h < 0.45 ? kDark : body;
    case BodyStyle::kPedestrian:
      if (h < 0.45) return kTrousers;
      if (h > 0.86) return kSkin;
      return body;
    case BodyStyle::kCone: return (h > 0.5 && h < 0.65) ? kWhite : body;
    case BodyStyle::kBarrier: return (side && static_cast<int>(h * 4) % 2 == 1) ? kRed : body;
  }
  return body;
}

// Sutherland-Hodgman against the plane z = near.
std::vector<Vec3> ClipNear(const std::vector<Vec3>& poly, double near) {
  std::vector<Vec3> out;
  for (size_t i = 0; i < poly.size(); ++i) {
    const Vec3& a = poly[i];
    const Vec3& b = poly[(i + 1) % poly.size()];
    const bool ina = a.z() >= near, inb = b.z() >= near;
    if (ina) out.push_back(a);
    if (ina != inb) {
      const double t = (near - a.z()) / (b.z() - a.z());
      out.push_back(a + t * (b - a));
    }
  }
  return out;
}

// A face of a box that faces the camera, clipped to the near plane and projected.
struct VisibleFace {
  int kind;
  Vec3 n;             // camera frame
  double plane;       // n . X for points X on the face
  double zmin, zmax;  // depth range of the clipped face
  std::vector<cv::Point2d> uv;
};

// The box's corners in the camera frame (Box3::Corners() order); false when every one of them
// is behind the near plane, so nothing is to be drawn.
bool CornersInCamera(const Eigen::Isometry3d& global_to_cam, const Box3& box, std::array<Vec3, 8>* cc) {
  const std::array<Vec3, 8> cg = box.Corners();
  bool any_in_front = false;
  for (int i = 0; i < 8; ++i) {
    (*cc)[i] = global_to_cam * cg[i];
    any_in_front |= (*cc)[i].z() >= CameraRenderer::kNear;
  }
  return any_in_front;
}

// Face f when it faces the camera and some of it lands in the image: its projection, and in
// *bound the pixels (inside the image) its outline spans.
std::optional<VisibleFace> ProjectFace(int f, const std::array<Vec3, 8>& cc, const Eigen::Matrix3d& rot_cam,
                                       const Eigen::Matrix3d& K, const cv::Rect& image_rect, cv::Rect* bound) {
  const Face& face = kFaces[f];
  const Vec3 n = rot_cam * face.normal_local;
  const double plane = n.dot(cc[face.idx[0]]);
  if (plane >= 0) return std::nullopt;  // faces away from the camera (or edge-on)
  std::vector<Vec3> poly;
  for (int k : face.idx) poly.push_back(cc[k]);
  poly = ClipNear(poly, CameraRenderer::kNear);
  if (poly.size() < 3) return std::nullopt;
  VisibleFace vis{f, n, plane, 1e18, -1e18, {}};
  double umin = 1e18, umax = -1e18, vmin = 1e18, vmax = -1e18;
  for (const Vec3& p : poly) {
    const Vec3 q = K * p;
    const cv::Point2d uv(q.x() / q.z(), q.y() / q.z());
    vis.uv.push_back(uv);
    vis.zmin = std::min(vis.zmin, p.z()), vis.zmax = std::max(vis.zmax, p.z());
    umin = std::min(umin, uv.x), umax = std::max(umax, uv.x);
    vmin = std::min(vmin, uv.y), vmax = std::max(vmax, uv.y);
  }
  // Clamp before converting: a vertex just past the near plane can project very far away.
  const double lim = 1e6;
  umin = std::clamp(umin, -lim, lim), umax = std::clamp(umax, -lim, lim);
  vmin = std::clamp(vmin, -lim, lim), vmax = std::clamp(vmax, -lim, lim);
  const cv::Rect outline(cv::Point(static_cast<int>(std::floor(umin)), static_cast<int>(std::floor(vmin))),
                         cv::Point(static_cast<int>(std::ceil(umax)) + 1, static_cast<int>(std::ceil(vmax)) + 1));
  *bound = outline & image_rect;
  if (bound->empty()) return std::nullopt;
  return vis;
}

// Fills `face_mask` (the ROI's size) with the face's outline, relative to the ROI.
void FillFaceMask(const VisibleFace& vis, const cv::Rect& roi, cv::Mat& face_mask) {
  constexpr int kShift = 4;  // sub-pixel vertex precision for fillConvexPoly
  face_mask.setTo(0);
  std::vector<cv::Point> pts;
  for (const cv::Point2d& p : vis.uv) {
    // Relative to the ROI; clamped far outside it so the fixed-point values cannot overflow.
    const double x = std::clamp(p.x - roi.x, -1e5, 1e5), y = std::clamp(p.y - roi.y, -1e5, 1e5);
    pts.emplace_back(static_cast<int>(std::lround(x * (1 << kShift))),
                     static_cast<int>(std::lround(y * (1 << kShift))));
  }
  cv::fillConvexPoly(face_mask, pts, cv::Scalar(255), cv::LINE_8, kShift);
}

// What one box's pixels are painted with and where: its id and look, the height frame of its
// detail bands (camera frame), the camera's rays and the buffers.
struct BoxPainter {
  const SceneBox& sb;
  cv::Vec3b body;
  Vec3 up_cam;       // the global up, in the camera frame
  double up_bottom;  // up_cam . the box's bottom corner
  double height;     // the box's
  const Eigen::Isometry3d& global_to_cam;
  const std::vector<double>& xn;  // normalised ray coordinates per column
  const std::vector<double>& yn;  // and per row
  cv::Mat& image;
  cv::Mat& ids;
  cv::Mat& zbuf;
};

// The face's pixels of `face_mask` (over `roi`) that win the z-test: their depth, the box's id and
// the shaded colour of the face's detail band there.
void PaintFace(const BoxPainter& p, const VisibleFace& vis, const cv::Rect& roi, const cv::Mat& face_mask) {
  const Vec3 n_global = p.global_to_cam.linear().transpose() * vis.n;
  for (int r = 0; r < roi.height; ++r) {
    const uint8_t* m = face_mask.ptr<uint8_t>(r);
    const int v = roi.y + r;
    float* z_row = p.zbuf.ptr<float>(v);
    int* id_row = p.ids.ptr<int>(v);
    cv::Vec3b* px = p.image.ptr<cv::Vec3b>(v);
    for (int c = 0; c < roi.width; ++c) {
      if (!m[c]) continue;
      const int u = roi.x + c;
      const Vec3 d(p.xn[u], p.yn[v], 1.0);
      const double denom = vis.n.dot(d);
      if (denom >= -1e-12) continue;
      // Camera-frame depth of the face plane along this ray, clamped to the face's own depth
      // range: fillConvexPoly also fills boundary pixels whose rays miss a face seen almost
      // edge-on, where the plane depth is meaningless and would win the z-test wrongly.
      const double z = std::clamp(vis.plane / denom, vis.zmin, vis.zmax);
      if (z >= z_row[u]) continue;
      z_row[u] = static_cast<float>(z);
      id_row[u] = p.sb.id;
      const double h = std::clamp((p.up_cam.dot(z * d) - p.up_bottom) / p.height, 0.0, 1.0);
      px[u] = CameraRenderer::Shade(DetailColor(p.sb.style, vis.kind, h, p.body), n_global);
    }
  }
}

}  // namespace

CameraRenderer::CameraRenderer(CameraModel camera, const RoadNetwork* net) : cam_(std::move(camera)), shader_(net) {
  const Eigen::Matrix3d& K = cam_.K;
  yn_.resize(cam_.height);
  xn_.resize(cam_.width);
  for (int v = 0; v < cam_.height; ++v) yn_[v] = (v - K(1, 2)) / K(1, 1);
  for (int u = 0; u < cam_.width; ++u) xn_[u] = (u - K(0, 2)) / K(0, 0);
}

cv::Vec3b CameraRenderer::Shade(const cv::Vec3b& bgr, const Vec3& normal_global) {
  static const Vec3 kSun = Vec3(0.35, 0.5, 0.8).normalized();
  const double light = 0.45 + 0.55 * std::max(0.0, normal_global.dot(kSun));
  return cv::Vec3b(cv::saturate_cast<uint8_t>(bgr[0] * light), cv::saturate_cast<uint8_t>(bgr[1] * light),
                   cv::saturate_cast<uint8_t>(bgr[2] * light));
}

bool CameraRenderer::Project(const Eigen::Isometry3d& ego_to_global, const Vec3& p_global, Vec2* uv) const {
  const Vec3 p = (ego_to_global * cam_.sensor_to_ego).inverse() * p_global;
  if (p.z() < kNear) return false;
  const Vec3 q = cam_.K * p;
  *uv = Vec2(q.x() / q.z(), q.y() / q.z());
  return true;
}

void CameraRenderer::DrawGround(const Eigen::Isometry3d& cam_to_global, cv::Mat& image) const {
  const Eigen::Matrix3d R = cam_to_global.linear();
  const Vec3 o = cam_to_global.translation();
  cv::parallel_for_(cv::Range(0, cam_.height), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      cv::Vec3b* row = image.ptr<cv::Vec3b>(v);
      for (int u = 0; u < cam_.width; ++u) {
        const Vec3 d = R * Vec3(xn_[u], yn_[v], 1.0);
        const double horiz = std::hypot(d.x(), d.y());
        if (d.z() < -1e-6 && o.z() > 0) {
          const double t = -o.z() / d.z();
          const double dist = t * horiz;
          if (dist < 3000) {
            const Vec3 p = o + t * d;
            row[u] = shader_.GroundColor(p.x(), p.y(), dist);
            continue;
          }
          const cv::Vec3f h = GroundShader::Haze();
          row[u] = cv::Vec3b(h[0], h[1], h[2]);
          continue;
        }
        row[u] = GroundShader::SkyColor(d.z() / d.norm());
      }
    }
  });
}

void CameraRenderer::DrawBox(const Eigen::Isometry3d& global_to_cam, const SceneBox& sb, cv::Mat& image, cv::Mat& ids,
                             cv::Mat& zbuf, int* silhouette) const {
  *silhouette = 0;
  std::array<Vec3, 8> cc;
  if (!CornersInCamera(global_to_cam, sb.box, &cc)) return;  // wholly behind the camera: nothing to draw

  const Eigen::Matrix3d rot_cam = global_to_cam.linear() * sb.box.Rotation();
  const cv::Rect image_rect(0, 0, cam_.width, cam_.height);
  std::vector<VisibleFace> faces;
  cv::Rect roi;
  for (int f = 0; f < 6; ++f) {
    cv::Rect r;
    std::optional<VisibleFace> vis = ProjectFace(f, cc, rot_cam, cam_.K, image_rect, &r);
    if (!vis) continue;
    roi = roi.empty() ? r : (roi | r);
    faces.push_back(std::move(*vis));
  }
  if (faces.empty() || roi.empty()) return;

  const Vec3 up_cam = global_to_cam.linear() * Vec3::UnitZ();
  // Height above the box bottom of a camera-frame point X: up . X - up . bottom.
  const BoxPainter painter{sb,
                           cv::Vec3b(sb.bgr[0], sb.bgr[1], sb.bgr[2]),
                           up_cam,
                           up_cam.dot(cc[0]),
                           sb.box.wlh.z(),
                           global_to_cam,
                           xn_,
                           yn_,
                           image,
                           ids,
                           zbuf};
  cv::Mat union_mask = cv::Mat::zeros(roi.size(), CV_8U);
  cv::Mat face_mask(roi.size(), CV_8U);
  for (const VisibleFace& vis : faces) {
    FillFaceMask(vis, roi, face_mask);
    union_mask |= face_mask;
    PaintFace(painter, vis, roi, face_mask);
  }
  *silhouette = cv::countNonZero(union_mask);
}

RenderOutput CameraRenderer::Render(const Eigen::Isometry3d& ego_to_global, const std::vector<SceneBox>& boxes) const {
  RenderOutput out;
  out.image.create(cam_.height, cam_.width, CV_8UC3);
  out.ids = cv::Mat(cam_.height, cam_.width, CV_32SC1, cv::Scalar(-1));
  cv::Mat zbuf(cam_.height, cam_.width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  const Eigen::Isometry3d cam_to_global = ego_to_global * cam_.sensor_to_ego;
  const Eigen::Isometry3d global_to_cam = cam_to_global.inverse();
  DrawGround(cam_to_global, out.image);
  for (const SceneBox& b : boxes) {
    int silhouette = 0;
    DrawBox(global_to_cam, b, out.image, out.ids, zbuf, &silhouette);
    if (silhouette > 0) out.silhouette_pixels[b.id] = silhouette;
  }
  return out;
}

}  // namespace tbp::synthetic
