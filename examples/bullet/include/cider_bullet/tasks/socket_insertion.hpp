#pragma once
// Socket insertion: a plug (4 x 4 x 2.5 cm body, two 4 x 4 mm prongs 16 mm long, 19 mm apart)
// pushed down into a socket block with two 4.6 mm square holes (0.3 mm per side).
// Seated when the body rests on the block.

#include "cider_bullet/task_spec.hpp"

namespace cider_bullet {

TaskSpec socket_insertion(const Fit& fit = {});

}  // namespace cider_bullet
