#pragma once
// The fleet layer (target cider::fleet): robot-side actors streaming transitions to one learner
// over ZeroMQ, with parameter broadcasts back. See docs/fleet.md. The core library never
// includes these headers.

#include "cider/fleet/actor.hpp"
#include "cider/fleet/episode_staging.hpp"
#include "cider/fleet/fleet_episodes.hpp"
#include "cider/fleet/learner.hpp"
#include "cider/fleet/messages.hpp"
#include "cider/fleet/param_blob.hpp"
#include "cider/fleet/transport.hpp"
#include "cider/fleet/wire.hpp"
