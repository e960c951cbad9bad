#include "cider_bullet/depth_camera.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace cider_bullet {

void DepthCameraConfig::validate() const {
  validate_pinhole(pinhole(), "DepthCameraConfig");
  auto fail = [](const char* field, const char* what) {
    throw std::invalid_argument(std::string("DepthCameraConfig.") + field + " " + what);
  };
  if (!(near >= 0)) fail("near", "must be >= 0");
  if (!(far > near)) fail("far", "must be > near");
}

DepthCamera::DepthCamera(const DepthCameraConfig& config) : cfg_((config.validate(), config)), rays_(cfg_.pinhole()) {}

void DepthCamera::render(const Pose& gripper, const Boxes& world_boxes, std::vector<std::uint8_t>& out) const {
  std::vector<RayHit> hits;
  cast_frame(rays_, camera_pose(gripper), world_boxes, cfg_.far, hits);
  out.resize(hits.size());
  const double scale = 255.0 / (cfg_.far - cfg_.near);
  for (std::size_t i = 0; i < hits.size(); ++i) {
    const double level = std::round((std::max(hits[i].distance, cfg_.near) - cfg_.near) * scale);
    out[i] = static_cast<std::uint8_t>(std::min(255.0, level));
  }
}

}  // namespace cider_bullet
