#include "cider_bullet/camera_rays.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace cider_bullet {

void validate_pinhole(const PinholeGeometry& g, const char* config) {
  auto fail = [config](const char* field, const char* what) {
    throw std::invalid_argument(std::string(config) + "." + field + " " + what);
  };
  if (g.width < 1 || g.width > 1024) fail("width", "must be in [1, 1024]");
  if (g.height < 1 || g.height > 1024) fail("height", "must be in [1, 1024]");
  if (!(g.fov_deg > 0 && g.fov_deg < 170)) fail("fov_deg", "must be in (0, 170)");
  if (!g.eye.allFinite()) fail("eye", "must be finite");
  if (!g.look_at.allFinite()) fail("look_at", "must be finite");
  if ((g.look_at - g.eye).norm() < 1e-6) fail("look_at", "must differ from eye");
}

PinholeRays::PinholeRays(const PinholeGeometry& g) : width_(g.width), height_(g.height) {
  const Vec3 z = (g.look_at - g.eye).normalized();
  Vec3 x = z.cross(Vec3::UnitZ());
  if (x.norm() < 1e-6) x = Vec3::UnitX();
  x.normalize();
  const Vec3 y = z.cross(x);
  Mat3 R;
  R << x, y, z;
  mount_ = Pose::Identity();
  mount_.linear() = R;
  mount_.translation() = g.eye;
  const double t = std::tan(0.5 * g.fov_deg * std::acos(-1.0) / 180.0);
  tan_half_fov_ = t;
  rays_.reserve(static_cast<std::size_t>(g.width) * g.height);
  for (int r = 0; r < g.height; ++r)
    for (int c = 0; c < g.width; ++c) {
      const double u = (2.0 * (c + 0.5) / g.width - 1.0) * t, v = (2.0 * (r + 0.5) / g.height - 1.0) * t;
      rays_.push_back(Vec3(u, v, 1.0).normalized());
    }
}

RayHit cast_ray(const Vec3& o, const Vec3& d, const Boxes& boxes, double limit) {
  RayHit hit{-1, limit};
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    const double t = ray_box(o, d, boxes[i]);
    if (t < hit.distance) hit = RayHit{static_cast<int>(i), t};
  }
  return hit;
}

namespace {

// Pixels [lo, hi) of one image axis whose rays can meet the box: its corners' slopes (coordinate
// over depth) mapped to pixel positions, one pixel of margin for rounding.
struct PixelSpan {
  int lo = 0, hi = 0;
};
PixelSpan span(double slope_min, double slope_max, double tan_half_fov, int pixels) {
  auto position = [&](double slope) { return (slope / tan_half_fov + 1.0) * 0.5 * pixels - 0.5; };
  const double lo = std::floor(position(slope_min)) - 1, hi = std::ceil(position(slope_max)) + 2;
  return {static_cast<int>(std::clamp(lo, 0.0, static_cast<double>(pixels))),
          static_cast<int>(std::clamp(hi, 0.0, static_cast<double>(pixels)))};
}

}  // namespace

void cast_frame(const PinholeRays& rays, const Pose& camera, const Boxes& boxes, double limit, std::vector<RayHit>& hits) {
  const int w = rays.width(), h = rays.height();
  const std::vector<Vec3>& local = rays.rays();
  std::vector<Vec3> directions(local.size());
  for (std::size_t i = 0; i < local.size(); ++i) directions[i] = camera.linear() * local[i];
  hits.assign(local.size(), RayHit{-1, limit});
  const Vec3 o = camera.translation();
  const Pose to_camera = camera.inverse();
  for (std::size_t b = 0; b < boxes.size(); ++b) {
    const Box& box = boxes[b];
    PixelSpan cols{0, w}, rows{0, h};
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    bool in_front = true;
    for (int k = 0; k < 8 && in_front; ++k) {
      const Vec3 corner(k & 1 ? box.half.x() : -box.half.x(), k & 2 ? box.half.y() : -box.half.y(),
                        k & 4 ? box.half.z() : -box.half.z());
      const Vec3 p = to_camera * (box.pose * corner);
      in_front = p.z() > 1e-6;
      const Eigen::Vector2d slope(p.x() / p.z(), p.y() / p.z());
      lo = lo.cwiseMin(slope);
      hi = hi.cwiseMax(slope);
    }
    if (in_front) {
      cols = span(lo.x(), hi.x(), rays.tan_half_fov(), w);
      rows = span(lo.y(), hi.y(), rays.tan_half_fov(), h);
    }
    for (int r = rows.lo; r < rows.hi; ++r)
      for (int c = cols.lo; c < cols.hi; ++c) {
        const std::size_t i = static_cast<std::size_t>(r) * w + c;
        const double t = ray_box(o, directions[i], box);
        if (t < hits[i].distance) hits[i] = RayHit{static_cast<int>(b), t};
      }
  }
}

Vec3 face_normal(const Box& b, const Vec3& p) {
  const Vec3 local = b.pose.linear().transpose() * (p - b.pose.translation());
  int axis = 0;
  double nearest = b.half[0] - std::abs(local[0]);
  for (int k = 1; k < 3; ++k) {
    const double gap = b.half[k] - std::abs(local[k]);
    if (gap < nearest) {
      nearest = gap;
      axis = k;
    }
  }
  return b.pose.linear().col(axis) * (local[axis] < 0 ? -1.0 : 1.0);
}

}  // namespace cider_bullet
