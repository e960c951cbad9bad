#pragma once
// The live objects the harnesses load into, and their valid saved forms (the seed corpora are
// made from these by fuzz_make_seeds.cpp, so seeds and harnesses always agree on names and shapes).

#include "cider/algo/actor_critic.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/data/model_checkpoint.hpp"
#include "cider/algo/teacher_cache.hpp"
#include "cider/optim/adam.hpp"

#include <memory>

namespace cider::fuzz {

inline ObservationSpec fixture_spec() { return ObservationSpec{3, {CameraSpec{"wrist", 1, 2, 2}}}; }
inline constexpr int kFixtureActionDim = 2;

// `n` transitions whose values start at `offset`, in a ring of `capacity`.
inline ReplayBuffer fixture_buffer(int n, float offset, Eigen::Index capacity) {
  ReplayBuffer b(fixture_spec(), kFixtureActionDim, capacity);
  for (int i = 0; i < n; ++i) {
    Observation o{Vector::Constant(3, offset + float(i)), {std::vector<std::uint8_t>(4, std::uint8_t(i))}};
    Observation next{Vector::Constant(3, offset + float(i + 1)), {std::vector<std::uint8_t>(4, std::uint8_t(i + 1))}};
    b.add(o, Vector::Constant(kFixtureActionDim, 0.25f * float(i)), double(i), next, i == n - 1, false, i % 2 == 0);
  }
  return b;
}

// A model of two groups, its Adam and a replay buffer: what a learner's checkpoint holds.
struct CheckpointTarget {
  ParamStore<float> store;
  std::unique_ptr<Adam<float>> adam;
  ReplayBuffer buffer = fixture_buffer(3, 0.0f, 6);

  explicit CheckpointTarget(float offset) {
    store.add("encoder", "w", 3, 2);
    store.add("encoder", "b", 3, 1);
    store.add("actor", "w", 2, 3);
    for (int g = 0; g < store.num_groups(); ++g)
      for (Eigen::Index i = 0; i < store.values(g).size(); ++i) store.values(g)(i) = offset + 0.1f * float(g * 10 + i);
    adam = std::make_unique<Adam<float>>(store, GroupMask::all(), AdamConfig{1e-3, 0.9, 0.999, 1e-8});
    for (auto& s : adam->state()) {
      s.m.setConstant(offset);
      s.v.setConstant(offset * offset);
    }
    adam->set_steps(7);
  }

  void save(const std::filesystem::path& dir) const {
    CheckpointWriter w(dir);
    add_params(w, store);
    add_adam(w, "opt", *adam, store);
    buffer.save(w, "replay");
    w.meta()["note"] = "fuzz seed";
    w.commit();
  }

  // Loads `dir` into this target all-or-nothing (what the learners' resume does).
  void load(const std::filesystem::path& dir) {
    const CheckpointReader r(dir);
    CheckpointRestore restore(r);
    stage_params(restore, store);
    stage_adam(restore, "opt", *adam, store);
    buffer.stage_restore(r, restore, "replay");
    restore.commit();
  }
};

// Two archives of 5 and 3 transitions.
inline std::vector<Archive> fixture_archives() {
  std::vector<Archive> out;
  for (const int n : {5, 3}) {
    const ReplayBuffer b = fixture_buffer(n, float(n), n);
    out.push_back(make_archive("task" + std::to_string(n), {{&b, n}}, ArchiveConfig{}, 1));
  }
  return out;
}

// A small actor-critic over the fixture spec: its encoder and policy build the teacher cache.
inline ActorCriticConfig fixture_model_config() {
  ActorCriticConfig c;
  c.state_features = 4;
  c.trunk_features = 4;
  c.image_features = 2;
  c.num_masks = 1;
  c.actor_trunk.hidden = {4};
  c.critic_mlp.hidden = {4};
  c.critic_members = 2;
  return c;
}
inline constexpr std::uint64_t kFixtureTeacherHash = 0x5eed;

}  // namespace cider::fuzz
