#pragma once
// Industrial connector plugging: a housing with a 12 x 8 mm plug 15 mm long pushed along -x into
// a 12.4 x 8.4 mm blind socket (0.2 mm per side) in a wall on a pedestal.
// Plugged when the housing face meets the socket face.

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec connector_plugging(const Fit& fit = {});

}  // namespace cider_bullet
