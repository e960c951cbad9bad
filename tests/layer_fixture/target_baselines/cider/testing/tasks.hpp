#pragma once
// testing/ (rank 10, cider::tools) includes baselines/ (rank 9, cider::baselines): the rank allows
// it, but cider::tools links only cider::rl, so check_layers.py must refuse it.
#include "cider/baselines/td3bc.hpp"
