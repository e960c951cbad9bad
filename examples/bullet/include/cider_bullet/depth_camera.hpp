#pragma once
// A pinhole depth camera that casts one ray per pixel against oriented boxes (camera_rays.hpp).
// Output: uint8 range image, row-major, 0 = at `near`, 255 = at or beyond `far` (or nothing hit).

#include "cider_bullet/camera_rays.hpp"

#include <cstdint>
#include <vector>

namespace cider_bullet {

struct DepthCameraConfig {
  int width = 16;
  int height = 16;
  double fov_deg = 90.0;   // horizontal and vertical field of view
  double near = 0.02;      // m
  double far = 0.60;       // m
  // Mount on the gripper: eye and look-at point in the gripper frame; image "up" is towards +z.
  // Low, behind and to the side, so that the fixture is seen past the held object (the fixture
  // fills 5-15 % of the image when the operator reaches the entrance; 2-5 % from higher up).
  Vec3 eye = Vec3(0.06, -0.10, 0.03);
  Vec3 look_at = Vec3(-0.02, 0.10, -0.05);
  void validate() const;  // throws std::invalid_argument naming the field
  PinholeGeometry pinhole() const { return {width, height, fov_deg, eye, look_at}; }
};

class DepthCamera {
 public:
  explicit DepthCamera(const DepthCameraConfig& config);
  // Camera pose in the world (z forward, x right, y down) for a gripper pose.
  Pose camera_pose(const Pose& gripper) const { return rays_.camera_pose(gripper); }
  // Range image; `out` is resized to width*height.
  void render(const Pose& gripper, const Boxes& world_boxes, std::vector<std::uint8_t>& out) const;
  const DepthCameraConfig& config() const { return cfg_; }

 private:
  DepthCameraConfig cfg_;
  PinholeRays rays_;
};

}  // namespace cider_bullet
