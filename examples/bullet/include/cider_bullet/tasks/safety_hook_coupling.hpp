#pragma once
// Safety hook coupling: a buckle with three 4 x 4 mm pins 12 mm long in a triangle pushed into
// three 4.6 mm holes (0.3 mm per side) of a receptacle pitched 15 degrees, so the
// approach is diagonal and needs a pitch rotation. Coupled when the buckle face meets it.

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec safety_hook_coupling(const Fit& fit = {});

}  // namespace cider_bullet
