#pragma once
// testing/ (rank 9, cider::tools) includes baselines/ (rank 8, cider::baselines): the rank allows
// it, but cider::tools links only cider::rl, so check_layers.py must refuse it.
#include "cider/baselines/ewc.hpp"
