#pragma once
// Polyak averaging of a target group towards its online group: target <- (1 - tau) target + tau online.

#include "cider/core/params.hpp"

namespace cider {

template <class T>
void polyak_update(ParamStore<T>& store, int online, int target, double tau) {
  if (!(tau >= 0 && tau <= 1)) throw std::invalid_argument("polyak_update: tau must be in [0, 1]");
  store.require_same_layout(online, target);
  store.values(target) = T(1 - tau) * store.values(target) + T(tau) * store.values(online);
}

}  // namespace cider
