#include "cider_bullet/rgb_camera.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace cider_bullet {

void RgbCameraConfig::validate() const {
  validate_pinhole(pinhole(), "RgbCameraConfig");
  auto fail = [](const char* field, const char* what) {
    throw std::invalid_argument(std::string("RgbCameraConfig.") + field + " " + what);
  };
  if (!(far > 0 && std::isfinite(far))) fail("far", "must be finite and > 0");
  if (!(light_direction.allFinite() && light_direction.norm() > 1e-9)) fail("light_direction", "must be finite and non-zero");
  if (!(ambient >= 0 && ambient <= 1)) fail("ambient", "must be in [0, 1]");
}

RgbCameraConfig mirrored_wrist_camera(RgbCameraConfig c) {
  c.eye.x() = -c.eye.x();
  c.look_at.x() = -c.look_at.x();
  return c;
}

RgbCamera::RgbCamera(const RgbCameraConfig& config)
    : cfg_((config.validate(), config)), rays_(cfg_.pinhole()), light_(cfg_.light_direction.normalized()) {}

void RgbCamera::render(const Pose& gripper, const ColouredBoxes& world, std::vector<std::uint8_t>& out) const {
  if (world.colours.size() != world.boxes.size())
    throw std::invalid_argument("RgbCamera::render: " + std::to_string(world.boxes.size()) + " boxes but " +
                                std::to_string(world.colours.size()) + " colours");
  const Pose cam = camera_pose(gripper);
  const Vec3 o = cam.translation();
  std::vector<RayHit> hits;
  cast_frame(rays_, cam, world.boxes, cfg_.far, hits);
  const std::size_t n = hits.size();
  out.resize(3 * n);
  for (std::size_t i = 0; i < n; ++i) {
    const RayHit& hit = hits[i];
    Rgb c = cfg_.background;
    if (hit.box >= 0) {
      const Vec3 d = cam.linear() * rays_.rays()[i];
      const Box& b = world.boxes[hit.box];
      const double lit = std::max(0.0, face_normal(b, o + hit.distance * d).dot(light_));
      const double shade = cfg_.ambient + (1.0 - cfg_.ambient) * lit;
      const Rgb& base = world.colours[hit.box];
      auto level = [shade](std::uint8_t v) { return static_cast<std::uint8_t>(std::lround(std::min(255.0, v * shade))); };
      c = Rgb{level(base.r), level(base.g), level(base.b)};
    }
    out[i] = c.r;
    out[n + i] = c.g;
    out[2 * n + i] = c.b;
  }
}

}  // namespace cider_bullet
