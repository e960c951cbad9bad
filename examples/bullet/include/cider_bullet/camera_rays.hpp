#pragma once
// What the wrist cameras share: a pinhole mounted on the gripper with one unit ray per pixel, and
// the first box a ray hits (exact slab test; Bullet's rayTest is unreliable at millimetre scale).

#include "cider_bullet/geometry.hpp"

#include <vector>

namespace cider_bullet {

// Pinhole geometry: eye and look-at point in the gripper frame, image "up" towards the gripper's
// +z, the same horizontal and vertical field of view. The camera frame has z forward, x right and
// y down; rays are row-major. validate_pinhole throws std::invalid_argument naming
// "<config>.<field>".
struct PinholeGeometry {
  int width = 0;
  int height = 0;
  double fov_deg = 0;
  Vec3 eye = Vec3::Zero();
  Vec3 look_at = Vec3::Zero();
};
void validate_pinhole(const PinholeGeometry& g, const char* config);

class PinholeRays {
 public:
  explicit PinholeRays(const PinholeGeometry& g);  // expects a validated geometry
  int width() const { return width_; }
  int height() const { return height_; }
  double tan_half_fov() const { return tan_half_fov_; }
  Pose camera_pose(const Pose& gripper) const { return gripper * mount_; }
  const std::vector<Vec3>& rays() const { return rays_; }  // unit directions, camera frame

 private:
  Pose mount_;  // camera in the gripper frame
  std::vector<Vec3> rays_;
  int width_ = 0, height_ = 0;
  double tan_half_fov_ = 0;
};

struct RayHit {
  int box = -1;         // index into the boxes, -1 if nothing was hit before the limit
  double distance = 0;  // to the hit, or the limit
};

// First box hit by the ray (origin o, unit direction d) closer than `limit`; on a tie the lower
// index wins.
RayHit cast_ray(const Vec3& o, const Vec3& d, const Boxes& boxes, double limit);

// cast_ray for every ray of a frame taken from camera pose `camera` (world frame), the same hits
// bit for bit, faster: each box is tested only against the pixels inside its projected bounds
// (all pixels if it reaches behind the camera). `hits` is resized to rays.rays().size().
void cast_frame(const PinholeRays& rays, const Pose& camera, const Boxes& boxes, double limit, std::vector<RayHit>& hits);

// Outward unit normal, in b's parent frame, of the face of b nearest to the point p on its surface.
Vec3 face_normal(const Box& b, const Vec3& p);

}  // namespace cider_bullet
