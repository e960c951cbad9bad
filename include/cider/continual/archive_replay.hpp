#pragma once
// Finetune+Replay's replay policy: stage k's online buffer starts with every archived transition
// of tasks < k, so RL samples old and new tasks' transitions alike. With to_actor false only the
// critics do: the actor's RL loss is kept to the stage's own task. (Every old transition is
// replayed only if the archives keep every one: ArchiveConfig::capacity 0.)

#include "cider/continual/continual_method.hpp"
#include "cider/core/config_fields.hpp"

namespace cider {

struct ArchiveReplayConfig {
  bool to_actor = true;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.value("replay_to_actor", c.to_actor);
  }
};

class ArchiveReplay : public ReplayPolicy {
 public:
  explicit ArchiveReplay(ArchiveReplayConfig config = {}) : config_(config) {}
  bool actor_sees_preloaded() const override { return config_.to_actor; }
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
  ArchiveReplayConfig config_;
};

}  // namespace cider
