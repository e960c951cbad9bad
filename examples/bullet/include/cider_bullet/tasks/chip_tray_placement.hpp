#pragma once
// Chip-tray placement: a 31.5 x 13.6 x 1.2 cm tray lowered into a 31.7 x 13.8 cm slot 1 cm deep
// (1 mm per side). Placed when the tray lies flat on the slot floor.

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec chip_tray_placement(const Fit& fit = {});

}  // namespace cider_bullet
