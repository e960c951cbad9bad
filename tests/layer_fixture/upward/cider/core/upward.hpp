#pragma once
// A core header that includes a learner: check_layers.py must refuse it.
#include "cider/algo/rlpd.hpp"
