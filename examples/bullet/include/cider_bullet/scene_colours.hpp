#pragma once
// Colours for the RGB camera: a box list with one colour per box, and the fixed palette of the
// part kinds of a task scene (the same in every task, so colour says what a part is, not which
// task it belongs to).

#include "cider_bullet/geometry.hpp"

#include <cstdint>
#include <vector>

namespace cider_bullet {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

namespace palette {
constexpr Rgb table{170, 168, 160};       // light grey
constexpr Rgb fixture{40, 95, 215};       // blue
constexpr Rgb held{240, 140, 20};         // orange
constexpr Rgb finger{60, 60, 64};         // dark grey
constexpr Rgb background{24, 24, 24};     // nothing hit
}  // namespace palette

// Boxes in one frame, boxes[i] painted colours[i].
struct ColouredBoxes {
  Boxes boxes;
  std::vector<Rgb> colours;
  void add(const Boxes& more, Rgb colour);
  std::size_t size() const { return boxes.size(); }
};

}  // namespace cider_bullet
