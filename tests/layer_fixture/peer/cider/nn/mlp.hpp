#pragma once
// nn/ includes optim/, its peer on the same rank (and in the same CMake target, cider::core):
// check_layers.py must refuse it.
#include "../optim/adam.hpp"
