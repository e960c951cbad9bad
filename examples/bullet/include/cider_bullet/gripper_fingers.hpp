#pragma once
// Visual-only parallel-jaw fingers for the cameras (the physics holds the object in a PD grip and
// has no fingers): two pads in the gripper frame on the -y and +y sides of the held object's
// bounding box, gripping its top 2 mm and reaching 40 mm above it.

#include "cider_bullet/geometry.hpp"

namespace cider_bullet {

// `held` in the object's own frame; the pads are placed as if the gripper frame were that frame.
Boxes gripper_fingers(const Boxes& held);

}  // namespace cider_bullet
