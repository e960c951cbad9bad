#pragma once
// A pinhole colour camera on the gripper: one ray per pixel against coloured boxes
// (camera_rays.hpp), each hit painted with its box's colour under Lambertian shading from a fixed
// light direction plus ambient light, misses painted the background colour. Output: uint8,
// 3 x height x width, channel-major (all red, then green, then blue; rows top to bottom).

#include "cider_bullet/camera_rays.hpp"
#include "cider_bullet/scene_colours.hpp"

#include <cstdint>
#include <vector>

namespace cider_bullet {

struct RgbCameraConfig {
  int width = 64;
  int height = 64;
  double fov_deg = 90.0;  // horizontal and vertical field of view
  double far = 1.5;       // m; rays stop here and see the background
  // Mount: eye and look-at point in the gripper frame, image "up" towards the gripper's +z. The
  // default is the depth camera's: low, behind and to the +x side of the held object.
  Vec3 eye = Vec3(0.06, -0.10, 0.03);
  Vec3 look_at = Vec3(-0.02, 0.10, -0.05);
  Vec3 light_direction = Vec3(0.4, -0.6, 1.0);  // towards the light, world frame (normalised)
  double ambient = 0.3;   // brightness of a face turned away from the light; 1 at the light
  Rgb background = palette::background;
  void validate() const;  // throws std::invalid_argument naming the field
  PinholeGeometry pinhole() const { return {width, height, fov_deg, eye, look_at}; }
};

// The second wrist view: the default mount mirrored to the gripper's -x side.
RgbCameraConfig mirrored_wrist_camera(RgbCameraConfig c = {});

class RgbCamera {
 public:
  explicit RgbCamera(const RgbCameraConfig& config);
  Pose camera_pose(const Pose& gripper) const { return rays_.camera_pose(gripper); }
  // `out` is resized to 3 * width * height.
  void render(const Pose& gripper, const ColouredBoxes& world, std::vector<std::uint8_t>& out) const;
  const RgbCameraConfig& config() const { return cfg_; }

 private:
  RgbCameraConfig cfg_;
  PinholeRays rays_;
  Vec3 light_;
};

}  // namespace cider_bullet
