#pragma once
// The part of a checkpoint every online learner loop shares: the RLPD learner (parameters,
// optimisers, generator) and its online and demo buffers, under fixed names. OnlineTrainer and
// the fleet's learner add their own counters to the same checkpoint.

#include "cider/algo/rlpd.hpp"

namespace cider {

template <class T>
void save_learner_and_buffers(CheckpointWriter& w, const Rlpd<T>& learner, const ReplayBuffer& online, const ReplayBuffer& demo) {
  learner.save(w);
  online.save(w, "replay/online");
  demo.save(w, "replay/demo");
}

template <class T>
void stage_restore_learner_and_buffers(const CheckpointReader& r, CheckpointRestore& restore, Rlpd<T>& learner, ReplayBuffer& online,
                                       ReplayBuffer& demo) {
  learner.stage_restore(r, restore);
  online.stage_restore(r, restore, "replay/online");
  demo.stage_restore(r, restore, "replay/demo");
}

}  // namespace cider
