#pragma once
// Finetune+Replay's replay policy: stage k's online buffer starts with every archived transition
// of tasks < k, so RL samples old and new tasks' transitions alike. With to_actor false only the
// critics do: the actor's RL loss is kept to the stage's own task.

#include "cider/algo/continual_method.hpp"

namespace cider {

class ArchiveReplay : public ReplayPolicy {
 public:
  explicit ArchiveReplay(bool to_actor = true) : to_actor_(to_actor) {}
  bool actor_sees_preloaded() const override { return to_actor_; }
  Eigen::Index preload_size(const ArchiveStore& archives) const override {
    Eigen::Index n = 0;
    for (const Archive& a : archives.archives()) n += a.transitions.size();
    return n;
  }
  void preload(const ArchiveStore& archives, ReplayBuffer& online) const override {
    for (const Archive& a : archives.archives())
      for (Eigen::Index i = 0; i < a.transitions.size(); ++i) append_transition(a.transitions, i, online);
  }

 private:
  bool to_actor_;
};

}  // namespace cider
