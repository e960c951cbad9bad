#pragma once
// TD3+BC (Fujimoto & Gu, 2021) on the networks of an Rlpd learner, for offline RL.
//
// The deterministic actor is pi(s) = tanh(mean(s)) of the learner's Gaussian policy (the same
// action PolicyRunner deploys); a target actor lives in the extra parameter group "actor_target"
// (same layout as "actor"), added to the learner's store by the Td3Bc constructor.
//   critic target  y = r + gamma (1 - terminated) min_e Q_target,e(s', a'),
//                  a' = clip(pi_target(s') + clip(sigma eps, -c, c), -1, 1), eps ~ N(0, 1)
//                  (pi_target on the online encoder's features, Q_target on the target encoder's,
//                  as in Rlpd's TD target)
//   critic loss    mean over members and batch of (Q_e(s, a) - y)^2   (Rlpd::critic_loss)
//   actor loss     -lambda mean Q_1(s, pi(s)) + mean_b ||pi(s_b) - a_b||^2,
//                  lambda = alpha / mean|Q_1(s, pi(s))| held constant (floored at 1e-6)
// One step() = one critic update on a fresh batch; every policy_delay-th step the actor is updated
// on the same batch and all targets (encoder, critic, actor) move by Polyak averaging with tau.
// Batches, gamma, tau, routing and the optimisers (critic and actor streams) are the learner's.
// Note the behaviour-cloning term sums over action dimensions as written above; the reference
// implementation's F.mse_loss averages over them (a factor 1 / action_dim on that term).

#include "cider/algo/rlpd.hpp"

#include <optional>

namespace cider {

namespace groups {
inline const std::string actor_target = "actor_target";
}  // namespace groups

struct Td3BcConfig {
  double alpha = 10.0;
  double policy_noise = 0.2;
  double noise_clip = 0.5;
  int policy_delay = 2;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("alpha", c.alpha, Range::closed(0, 1e6));
    v.number("policy_noise", c.policy_noise, Range::closed(0, 10));
    v.number("noise_clip", c.noise_clip, Range::closed(0, 10));
    v.number("policy_delay", c.policy_delay, Range::closed(1, 1000));
  }
  void validate(const std::string& where = "Td3BcConfig") const { check_config(*this, where); }
};

struct Td3BcStats {
  double critic_loss = 0;
  double actor_loss = 0;  // of the last actor update
  double lambda = 0;      // alpha / mean|Q_1| of the last actor update
  double target_mean = 0;  // mean TD target of the batch
  bool actor_updated = false;
};

// Target policy smoothing: clip(action + clip(sigma * eps, -clip, clip), -1, 1), eps standard normal.
template <class T, class A, class E>
void smooth_target_action(const Eigen::MatrixBase<A>& action, const Eigen::MatrixBase<E>& standard_normal, double sigma, double clip,
                          Matrix<T>& out) {
  if (action.rows() != standard_normal.rows() || action.cols() != standard_normal.cols())
    throw std::invalid_argument("smooth_target_action: action and noise differ in shape");
  out = (action.array() + (T(sigma) * standard_normal.array()).cwiseMax(T(-clip)).cwiseMin(T(clip))).cwiseMax(T(-1)).cwiseMin(T(1)).matrix();
}

template <class T>
class Td3Bc {
 public:
  // The learner must outlive this object; one Td3Bc per learner (it owns "actor_target").
  Td3Bc(Rlpd<T>& learner, Td3BcConfig config, std::uint64_t seed) : learner_(learner), config_((config.validate(), config)) {
    ActorCritic<T>& m = learner_.model();
    if (m.store.find_group(groups::actor_target) >= 0)
      throw std::invalid_argument("Td3Bc: the learner already has an 'actor_target' group (one Td3Bc per learner)");
    std::mt19937_64 rng(seed);
    actor_target_ = GaussianPolicy<T>(m.store, groups::actor_target, m.encoder.out_features(), m.policy.config(), rng);
    m.store.copy_values(m.store.require_group(groups::actor), m.store.require_group(groups::actor_target));
    actor_mask_ = learner_.config().routing.mask(streams::actor, m.store);
  }

  // One critic update on a fresh batch of `data`, plus the delayed actor and target updates.
  Td3BcStats step(const ReplayBuffer& data) {
    normal_.reset();
    const Batch<T>& b = learner_.sample(data, data);
    Td3BcStats stats;
    stats.critic_loss = critic_update(b);
    stats.target_mean = last_target_mean_;
    if (++critic_updates_ % config_.policy_delay == 0) {
      stats.actor_loss = actor_update(b);
      stats.lambda = last_lambda_;
      stats.actor_updated = true;
      update_targets();
    }
    return stats;
  }

  // The TD target (1 x B) with smoothing noise eps (action_dim x B, standard normal).
  const Matrix<T>& td_target(const Batch<T>& b, const Matrix<T>& eps) {
    ActorCritic<T>& m = learner_.model();
    const ParamStore<T>& frozen = m.store;
    tape_target_.reset();
    const Var<T> next_state = view(tape_target_, b.next_state);
    const Var<T> z_next = m.encoder.forward(tape_target_, frozen, next_state, images(tape_target_, b.next_image));
    const Var<T> z_next_target = m.encoder_target.forward(tape_target_, frozen, next_state, images(tape_target_, b.next_image));
    smooth_target_action(actor_target_.mode(tape_target_, frozen, z_next).value(), eps, config_.policy_noise,
                            config_.noise_clip, next_action_);
    const auto q_next = colwise_min(m.critic_target.forward(tape_target_, frozen, z_next_target, view(tape_target_, next_action_))).value();
    target_ = (b.reward.array() + T(learner_.config().gamma) * b.not_terminated.array() * q_next.array()).matrix();
    return target_;
  }

  // -lambda mean Q_1(s, pi(s)) + mean_b ||pi(s_b) - a_b||^2 on tape t; sets last_lambda().
  // lambda = alpha / mean|Q_1| of this batch unless given (a fixed lambda makes the loss a smooth
  // function of the parameters, for gradient checks).
  template <class Store>
  Var<T> actor_loss(Tape<T>& t, Store& store, const Batch<T>& b, std::optional<double> lambda = std::nullopt) {
    ActorCritic<T>& m = learner_.model();
    const Var<T> z = m.encoder.forward(t, store, view(t, b.state), images(t, b.image));
    const Var<T> pi = m.policy.mode(t, store, z);
    const Var<T> q1 = slice_rows(m.critic.forward(t, store, z, pi), 0, 1);
    last_lambda_ = lambda ? *lambda : config_.alpha / std::max(1e-6, double(q1.value().array().abs().mean()));
    return scale(mean(q1), T(-last_lambda_)) + mean(colwise_sum(square(pi - view(t, b.action))));
  }

  double critic_update(const Batch<T>& b) {
    eps_.resize(learner_.model().action_dim(), b.size());
    for (Eigen::Index i = 0; i < eps_.size(); ++i) eps_(i) = T(normal_(learner_.rng()));
    td_target(b, eps_);
    tape_critic_.reset(learner_.critic_adam().mask());
    const Var<T> loss = learner_.critic_loss(tape_critic_, learner_.model().store, b, target_);
    last_target_mean_ = double(target_.mean());
    tape_critic_.backward(loss);
    learner_.critic_adam().step(learner_.model().store);
    return double(loss.value()(0, 0));
  }

  double actor_update(const Batch<T>& b) {
    tape_actor_.reset(actor_mask_);
    const Var<T> loss = actor_loss(tape_actor_, learner_.model().store, b);
    tape_actor_.backward(loss);
    learner_.actor_adam().step(learner_.model().store);
    return double(loss.value()(0, 0));
  }

  void update_targets() {
    ParamStore<T>& s = learner_.model().store;
    const double tau = learner_.config().tau;
    polyak_update(s, s.require_group(groups::critic), s.require_group(groups::critic_target), tau);
    polyak_update(s, s.require_group(groups::encoder), s.require_group(groups::encoder_target), tau);
    polyak_update(s, s.require_group(groups::actor), s.require_group(groups::actor_target), tau);
  }

  const Matrix<T>& last_target_action() const { return next_action_; }
  double last_lambda() const { return last_lambda_; }
  long long critic_updates() const { return critic_updates_; }
  const GaussianPolicy<T>& actor_target() const { return actor_target_; }
  const Td3BcConfig& config() const { return config_; }
  Rlpd<T>& learner() { return learner_; }

 private:
  static Var<T> view(Tape<T>& t, const Matrix<T>& m) { return t.view(m); }
  const std::vector<Var<T>>& images(Tape<T>& t, const std::vector<Matrix<T>>& imgs) { return t.views(imgs, image_vars_); }

  Rlpd<T>& learner_;
  Td3BcConfig config_;
  GaussianPolicy<T> actor_target_;
  GroupMask actor_mask_;
  Tape<T> tape_target_, tape_critic_, tape_actor_;
  Matrix<T> eps_, next_action_, target_;
  std::vector<Var<T>> image_vars_;
  std::normal_distribution<double> normal_;
  long long critic_updates_ = 0;
  double last_lambda_ = 0, last_target_mean_ = 0;
};

}  // namespace cider
