#pragma once
// Phone-box closing: a lid 17.8 x 8.8 cm with 0.7 mm walls and a 2.5 cm skirt (inside
// 17.66 x 8.66 cm) lowered over a 17.5 x 8.6 x 4 cm box (0.8 / 0.3 mm per side). Closed when
// the lid rests flat on the box.

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec phone_box_closing(const Fit& fit = {});

}  // namespace cider_bullet
