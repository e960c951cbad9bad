#pragma once
// The small PointReach learner the learning tests share (their tasks are cider::PointReachTasks):
// 64-wide networks that solve one task in a few hundred env steps.

#include "cider/testing/point_reach_tasks.hpp"

namespace cider::test {

// 64-wide networks, batch 128, the entropy target of 2-D actions.
inline RlpdConfig small_rlpd() {
  RlpdConfig c;
  c.batch_size = 128;
  c.target_entropy = -1.0;
  c.model.trunk_features = 64;
  c.model.actor_trunk.hidden = {64, 64};
  c.model.critic_mlp.hidden = {64, 64};
  return c;
}

}  // namespace cider::test
