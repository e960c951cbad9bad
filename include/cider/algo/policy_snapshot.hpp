#pragma once
// A deployable policy apart from its learner: the encoder and actor parameters of an
// ActorCritic, saved to and loaded from a checkpoint directory (kind cider.policy_snapshot). The
// experts of an experts run and the per-stage policies of an offline run are kept this way;
// cider_inspect_policy --snapshot replays one.

#include "cider/algo/actor_critic.hpp"
#include "cider/data/checkpoint.hpp"

#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

namespace cider {

// Encoder and actor parameters of one policy (an expert, for DisCoRL).
template <class T>
struct PolicySnapshot {
  VectorX<T> encoder, actor;
};

template <class T>
PolicySnapshot<T> snapshot_policy(const ActorCritic<T>& m) {
  return {m.store.values(m.store.require_group(groups::encoder)), m.store.values(m.store.require_group(groups::actor))};
}

// Loads a snapshot into a model of the same architecture; `what` names the snapshot in errors.
template <class T>
void load_policy(ActorCritic<T>& m, const PolicySnapshot<T>& s, const std::string& what = "policy snapshot") {
  VectorX<T>& enc = m.store.values(m.store.require_group(groups::encoder));
  VectorX<T>& act = m.store.values(m.store.require_group(groups::actor));
  if (s.encoder.size() != enc.size() || s.actor.size() != act.size())
    throw std::invalid_argument(what + " has " + std::to_string(s.encoder.size()) + " encoder and " + std::to_string(s.actor.size()) +
                                " actor parameters, the model " + std::to_string(enc.size()) + " and " + std::to_string(act.size()) +
                                " (a different architecture?)");
  enc = s.encoder;
  act = s.actor;
}

template <class T>
void save_policy_snapshot(const PolicySnapshot<T>& s, const std::filesystem::path& dir) {
  CheckpointWriter w(dir);
  w.add_matrix(groups::encoder, s.encoder);
  w.add_matrix(groups::actor, s.actor);
  w.meta() = json{{"kind", "cider.policy_snapshot"}};
  w.commit();
}

template <class T>
PolicySnapshot<T> load_policy_snapshot(const std::filesystem::path& dir) {
  const CheckpointReader r(dir);
  const std::string where = (dir / "manifest.json").string() + ": meta";
  if (json_get<std::string>(r.meta(), "kind", where) != "cider.policy_snapshot")
    throw std::runtime_error(where + ": kind is not 'cider.policy_snapshot'");
  const Matrix<T> e = r.matrix<T>(groups::encoder), a = r.matrix<T>(groups::actor);
  return {Eigen::Map<const VectorX<T>>(e.data(), e.size()), Eigen::Map<const VectorX<T>>(a.data(), a.size())};
}

// The snapshot of stage k (0-based) in a folder of per-stage snapshots: <folder>/<kk>.
inline std::filesystem::path stage_snapshot_dir(const std::filesystem::path& folder, std::size_t k) {
  char name[24];
  std::snprintf(name, sizeof name, "%02zu", k);
  return folder / name;
}

// Where expert_snapshot_hooks saves the policy of task number k (0-based): <run_dir>/experts/<kk>.
inline std::filesystem::path expert_snapshot_dir(const std::filesystem::path& run_dir, std::size_t k) {
  return stage_snapshot_dir(run_dir / "experts", k);
}

}  // namespace cider
