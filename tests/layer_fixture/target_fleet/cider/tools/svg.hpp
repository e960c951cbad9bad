#pragma once
// tools/ (rank 10, cider::tools) includes fleet/ (rank 9, cider::fleet): the rank allows it, but
// cider::tools does not link cider::fleet (nor ZeroMQ), so check_layers.py must refuse it.
#include "cider/fleet/transport.hpp"
