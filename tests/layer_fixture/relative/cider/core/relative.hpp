#pragma once
// A core header that includes a learner through a relative path: check_layers.py must refuse it.
#include "../algo/rlpd.hpp"
