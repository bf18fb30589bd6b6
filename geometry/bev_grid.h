// The BEV grid every module shares (docs/engine.md, docs/evaluation.md).
//
// Row i is forward x, column j is left y, both in the present LIDAR_TOP ego frame (yaw
// only). Cell i covers [min + i*res, min + (i+1)*res) with its centre at
// min + (i + 0.5) * res. Labels put metric points on the *lattice*: pixel
// nearbyint((x - min) / res) (half-to-even, as numpy), so a polygon vertex at x = 0 lands
// on pixel 100 of the default 200-cell grid; FIERY's labels sit a quarter cell off the
// feature cells because of this, and parity keeps it.
#pragma once

#include <cmath>
#include <sstream>
#include <string>
#include <utility>

namespace tbp::geometry {

struct BevAxis {
  double min = -50.0;
  double max = 50.0;
  double resolution = 0.5;

  int cells() const { return static_cast<int>(std::lround((max - min) / resolution)); }
  double CellCentre(int i) const { return min + (i + 0.5) * resolution; }
  // Label lattice coordinate of metric value v (may fall outside [0, cells)).
  double Lattice(double v) const { return std::nearbyint((v - min) / resolution); }
  // Half the extent, used by FIERY's normalised warp.
  double half_extent() const { return 0.5 * (max - min); }
};

struct BevGrid {
  BevAxis x;  // rows, forward
  BevAxis y;  // columns, left
  int rows() const { return x.cells(); }
  int cols() const { return y.cells(); }
};

// More cells per axis than this are refused: 4096 cells of 0.5 m are 2 km, beyond what any
// camera sees, and a grid of 50 km would make a label plane of gigabytes.
inline constexpr int kMaxGridCells = 4096;

// What is wrong with `grid`, or "": per axis, finite bounds with max > min, a positive
// resolution, and 1 .. kMaxGridCells cells.
inline std::string GridProblem(const BevGrid& grid) {
  for (const auto& [name, a] : {std::pair<const char*, const BevAxis&>{"x", grid.x}, {"y", grid.y}}) {
    std::ostringstream os;
    if (!(std::isfinite(a.min) && std::isfinite(a.max) && a.max > a.min)) {
      os << name << " bounds [" << a.min << ", " << a.max << "] must be finite with max > min";
    } else if (!(std::isfinite(a.resolution) && a.resolution > 0)) {
      os << name << " resolution " << a.resolution << " must be positive";
    } else if ((a.max - a.min) / a.resolution > kMaxGridCells) {
      os << name << " axis of " << (a.max - a.min) / a.resolution << " cells; at most " << kMaxGridCells
         << " are allowed";
    } else if (a.cells() < 1) {
      os << name << " axis has no cells";
    }
    if (!os.str().empty()) return os.str();
  }
  return "";
}

}  // namespace tbp::geometry
