#pragma once
// Toothbrush hanging: a flat package (6 x 18 cm card, 3 mm thick) with a 1.3 cm aperture 2 cm
// below its top, threaded along +y onto a 0.5 cm square hook 7 cm long on a wall. Done when the
// hook passes through the aperture 2 to 5 cm deep (it would hang there when released).

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec toothbrush_hanging(const Fit& fit = {});

}  // namespace cider_bullet
