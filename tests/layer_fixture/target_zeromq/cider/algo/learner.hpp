#pragma once
// algo/ (cider::rl) includes ZeroMQ, which only cider::fleet links: cider::cider must never need
// ZeroMQ, so check_layers.py must refuse it.
#include <zmq.hpp>
