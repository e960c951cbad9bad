#include "cider_bullet/scene_colours.hpp"

namespace cider_bullet {

void ColouredBoxes::add(const Boxes& more, Rgb colour) {
  append(boxes, more);
  colours.insert(colours.end(), more.size(), colour);
}

}  // namespace cider_bullet
