#pragma once
// How a learner's critics rate its own policy against stored data, per buffer (e.g. one task's
// archive). For every stored transition i: min_e Q_e(s_i, a_i) of the stored action,
// min_e Q_e(s_i, tanh(mean(s_i))) of the policy's deterministic action, and the distance between
// the two actions; discounted_returns gives the stored episodes' own returns to set beside them. Where the critics rate the
// policy's actions above the stored ones on a task the policy fails, they are extrapolating to
// actions no stored transition corrects, and the actor follows the error (docs/results.md: what
// Finetune + Replay does to its old tasks).

#include "cider/algo/actor_critic.hpp"
#include "cider/algo/observation_batch.hpp"

namespace cider {

struct CriticCheck {
  double q_stored = 0;           // mean min-Q of the stored actions
  double q_policy = 0;           // mean min-Q of the policy's actions
  double policy_preferred = 0;   // share of states where the policy's action has the higher min-Q
  double action_distance = 0;    // mean Euclidean distance between the two actions
};

// G_i = r_i + gamma G_{i+1} within an episode, an episode ending at a terminated or truncated
// transition. The transitions must be stored in the order they happened (a buffer that has not
// wrapped, or an archive that kept every transition); an unfinished last episode's sum stops at
// the buffer's end.
inline Eigen::VectorXd discounted_returns(const ReplayBuffer& buf, double gamma) {
  if (!(gamma >= 0 && gamma <= 1)) throw std::invalid_argument("discounted_returns: gamma must be in [0, 1]");
  if (buf.total_added() > buf.size())
    throw std::invalid_argument("discounted_returns: the buffer has wrapped, so its transitions are not in episode order");
  const Eigen::Index n = buf.size();
  Eigen::VectorXd g(n);
  double next = 0;
  for (Eigen::Index i = n - 1; i >= 0; --i) {
    if (buf.terminated()(i) || buf.truncated()(i)) next = 0;
    g(i) = double(buf.rewards()(i)) + gamma * next;
    next = g(i);
  }
  return g;
}

template <class T>
CriticCheck check_critic(const ActorCritic<T>& model, const ReplayBuffer& buf, Eigen::Index chunk = 1024) {
  if (chunk <= 0) throw std::invalid_argument("check_critic: chunk must be positive");
  if (buf.action_dim() != model.action_dim() || buf.spec().state_dim != model.spec().state_dim)
    throw std::invalid_argument("check_critic: the buffer's observations or actions do not fit the model");
  CriticCheck c;
  if (buf.empty()) return c;
  const ParamStore<T>& store = model.store;
  ObservationBatch<T> batch;
  for_each_feature_chunk(model.encoder, store, buf, chunk, batch, model.action_dim(), [&](Tape<T>& tape, const Var<T>& z, Eigen::Index) {
    const Var<T> mine = model.policy.mode(tape, store, z);
    const auto q_stored = colwise_min(model.critic.forward(tape, store, z, tape.view(batch.action.data(), batch.action.rows(), batch.action.cols()))).value();
    const auto q_policy = colwise_min(model.critic.forward(tape, store, z, mine)).value();
    c.q_stored += double(q_stored.sum());
    c.q_policy += double(q_policy.sum());
    c.policy_preferred += double((q_policy.array() > q_stored.array()).count());
    c.action_distance += double((mine.value() - batch.action).colwise().norm().sum());
  });
  const double n = double(buf.size());
  c.q_stored /= n;
  c.q_policy /= n;
  c.policy_preferred /= n;
  c.action_distance /= n;
  return c;
}

}  // namespace cider
