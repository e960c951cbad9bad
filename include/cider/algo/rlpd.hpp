#pragma once
// RLPD as used by HIL-SERL, with the paper's settings as defaults.
//
// One learner step with critic_actor_ratio = r makes r - 1 critic-only updates and one
// critic + actor + temperature update, each on a fresh symmetric batch (half online, half
// demonstrations/interventions). Critic target: y = r + gamma (1 - terminated) (min_e Q_target(s', a')
// - [entropy_backup] alpha log pi(a'|s')), a' ~ pi(s'); truncation is not termination. Actor loss:
// mean(alpha log pi(a~|s) - min_e Q(s, a~)). Temperature alpha = softplus(rho), loss alpha (H - H_target).
// Each stream has its own tape and Adam; the router decides which groups each stream updates.

#include "cider/algo/actor_critic.hpp"
#include "cider/data/augment.hpp"
#include "cider/data/model_checkpoint.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/core/config_fields.hpp"
#include "cider/optim/adam.hpp"
#include "cider/optim/polyak.hpp"

#include <cmath>
#include <functional>
#include <memory>
#include <random>
#include <sstream>

namespace cider {

struct RlpdConfig {
  ActorCriticConfig model;
  double gamma = 0.96;
  double tau = 0.005;
  AdamConfig adam{3e-4, 0.9, 0.999, 1e-8};
  int batch_size = 256;
  int critic_actor_ratio = 2;
  double target_entropy = -3.5;
  bool entropy_backup = true;
  // Weight of a behaviour-cloning term in the actor loss: over the batch's demonstration columns
  // (demonstrations and interventions), the mean squared distance between the deterministic action
  // tanh(mu(s)) and the recorded action, summed over action dimensions. 0 (the paper's RLPD) is off.
  double bc_weight = 0;
  int augment_pad = 4;  // random-crop padding for camera images (0 = off)
  // Threads of the learner's updates (0: one per hardware thread). The results do not depend on it:
  // the updates' GEMMs and layer norms split rows or columns so that every entry has one thread's bits.
  int threads = 1;
  GradientRouter routing = GradientRouter::preset("default");

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.section("model", c.model);
    v.number("gamma", c.gamma, Range::closed(0, 1));
    v.number("tau", c.tau, Range::closed(0, 1));
    v.number("lr", c.adam.lr, AdamConfig::kLr);
    v.number("adam_beta1", c.adam.beta1, AdamConfig::kBeta);
    v.number("adam_beta2", c.adam.beta2, AdamConfig::kBeta);
    v.number("adam_eps", c.adam.eps, AdamConfig::kEps);
    v.number("batch_size", c.batch_size, Range::closed(2, kMaxBatch));
    v.number("critic_actor_ratio", c.critic_actor_ratio, Range::closed(1, 1000));
    v.number("target_entropy", c.target_entropy, Range::closed(-1e6, 1e6));
    v.value("entropy_backup", c.entropy_backup);
    v.number("bc_weight", c.bc_weight, Range::closed(0, 1e6));
    v.number("augment_pad", c.augment_pad, Range::closed(0, 1024));
    v.number("threads", c.threads, Range::closed(0, 256));
    v.value("routing", c.routing);
  }
  void validate(const std::string& where = "RlpdConfig") const { check_config(*this, where); }
};

struct RlpdStats {
  double critic_loss = 0;
  double actor_loss = 0;
  double temperature = 0;
  double entropy = 0;
  double q_mean = 0;
  // Of the last critic update's TD targets y: their mean, and the mean of the part the entropy term
  // adds, -gamma (1 - terminated) alpha log pi(a'|s') (0 with entropy_backup off).
  double target_mean = 0;
  double target_entropy_term = 0;
};

template <class T>
class Rlpd {
 public:
  Rlpd(const ObservationSpec& spec, int action_dim, RlpdConfig config, std::uint64_t seed)
      : config_((config.validate(), std::move(config))), model_(spec, action_dim, config_.model, seed), rng_(seed ^ 0x9e3779b97f4a7c15ULL) {
    critic_mask_ = config_.routing.mask(streams::critic, model_.store);
    actor_mask_ = config_.routing.mask(streams::actor, model_.store);
    temperature_mask_ = config_.routing.mask(streams::temperature, model_.store);
    critic_adam_ = std::make_unique<Adam<T>>(model_.store, critic_mask_, config_.adam);
    actor_adam_ = std::make_unique<Adam<T>>(model_.store, actor_mask_, config_.adam);
    temperature_adam_ = std::make_unique<Adam<T>>(model_.store, temperature_mask_, config_.adam);
    if (config_.threads != 1) pool_ = std::make_unique<ThreadPool>(config_.threads);
    for (Tape<T>* t : {&tape_target_, &tape_critic_, &tape_actor_, &tape_temperature_}) t->set_pool(pool_.get());
    batch_.resize(spec, action_dim, config_.batch_size);
    for (const CameraSpec& c : spec.cameras) crops_.emplace_back(c.channels, c.height, c.width, config_.augment_pad);
  }

  // One learner step (critic_actor_ratio updates) on fresh symmetric batches. The actor and the
  // temperature update on the last critic batch; with actor_online_begin > 0 on a batch of their
  // own whose online half comes only from the online buffer's rows from actor_online_begin on
  // (e.g. a stage's own transitions after replayed ones; the buffer must not have wrapped).
  RlpdStats step(const ReplayBuffer& online, const ReplayBuffer& demo, Eigen::Index actor_online_begin = 0) {
    if (actor_online_begin > 0 && online.wrapped())
      throw std::logic_error("Rlpd::step: the actor's rows from " + std::to_string(actor_online_begin) +
                             " on are not the newest: the online buffer has wrapped");
    normal_.reset();  // the generator alone then determines the step (checkpoints store it)
    RlpdStats stats;
    for (int i = 0; i < config_.critic_actor_ratio; ++i) {
      sample(online, demo);
      stats.critic_loss = critic_update(batch_);
    }
    if (actor_online_begin > 0) sample(online, demo, actor_online_begin);
    actor_and_temperature_update(batch_, stats);
    stats.temperature = double(model_.alpha());
    stats.target_mean = last_target_mean_;
    stats.target_entropy_term = last_target_entropy_term_;
    return stats;
  }

  // TD target y (1 x B) from the target networks, a' ~ pi(s') drawn with noise eps_next.
  const Matrix<T>& td_target(const Batch<T>& b, const Matrix<T>& eps_next) {
    const ParamStore<T>& frozen = model_.store;
    tape_target_.reset();
    const Var<T> next_state = view(tape_target_, b.next_state);
    const Var<T> z_next = model_.encoder.forward(tape_target_, frozen, next_state, images(tape_target_, b.next_image));
    const Var<T> z_next_target = model_.encoder_target.forward(tape_target_, frozen, next_state, images(tape_target_, b.next_image));
    const SquashedSample<T> next = model_.policy.sample(tape_target_, frozen, z_next, view(tape_target_, eps_next));
    const auto q_next = colwise_min(model_.critic_target.forward(tape_target_, frozen, z_next_target, next.action)).value();
    const T backup = config_.entropy_backup ? model_.alpha() : T(0);
    target_ = (b.reward.array() +
               T(config_.gamma) * b.not_terminated.array() * (q_next.array() - backup * next.log_prob.value().array()))
                  .matrix();
    last_target_mean_ = double(target_.mean());
    last_target_entropy_term_ = -double(config_.gamma) * double(backup) *
                                double((b.not_terminated.array() * next.log_prob.value().array()).mean());
    return target_;
  }

  // mean over members and batch of (Q_e(s, a) - y)^2, on tape t with parameters from store.
  template <class Store>
  Var<T> critic_loss(Tape<T>& t, Store& store, const Batch<T>& b, const Matrix<T>& target) {
    const Var<T> z = model_.encoder.forward(t, store, view(t, b.state), images(t, b.image));
    const Var<T> q = model_.critic.forward(t, store, z, view(t, b.action));
    last_q_mean_ = double(q.value().mean());
    return mean(square(q - broadcast(view(t, target), model_.critic.members(), b.size())));
  }

  // mean(alpha log pi(a~|s) - min_e Q_e(s, a~)) with a~ drawn with noise eps; also the log-probs.
  template <class Store>
  std::pair<Var<T>, Var<T>> actor_loss(Tape<T>& t, Store& store, const Batch<T>& b, const Matrix<T>& eps, T alpha) {
    const Var<T> z = model_.encoder.forward(t, store, view(t, b.state), images(t, b.image));
    const SquashedSample<T> s = model_.policy.sample(t, store, z, view(t, eps));
    const Var<T> q = colwise_min(model_.critic.forward(t, store, z, s.action));
    return {mean(scale(s.log_prob, alpha) - q), s.log_prob};
  }

  // Mean over the demonstration columns of b of |tanh(mu(s)) - a|^2 (0 x 0 loss if there are none).
  template <class Store>
  Var<T> bc_loss(Tape<T>& t, Store& store, const Batch<T>& b) {
    const Eigen::Index demos = b.size() - b.demo_begin;
    bc_mask_.setZero(model_.action_dim(), b.size());
    if (demos > 0) bc_mask_.rightCols(demos).setConstant(T(1) / T(demos));
    const Var<T> z = model_.encoder.forward(t, store, view(t, b.state), images(t, b.image));
    return sum(mul(square(model_.policy.mode(t, store, z) - view(t, b.action)), view(t, bc_mask_)));
  }

  // One critic update on a given batch; returns the loss. Updates the Polyak targets.
  double critic_update(const Batch<T>& b) {
    fill_normal(eps_, model_.action_dim(), b.size());
    td_target(b, eps_);
    tape_critic_.reset(critic_mask_);
    const Var<T> loss = critic_loss(tape_critic_, model_.store, b, target_);
    tape_critic_.backward(loss);
    report_.record(streams::critic, model_.store);
    critic_adam_->step(model_.store);
    polyak_update(model_.store, model_.store.require_group(groups::critic), model_.store.require_group(groups::critic_target), config_.tau);
    polyak_update(model_.store, model_.store.require_group(groups::encoder), model_.store.require_group(groups::encoder_target), config_.tau);
    return double(loss.value()(0, 0));
  }

  // Actor update then temperature update on a given batch.
  void actor_and_temperature_update(const Batch<T>& b, RlpdStats& stats) {
    fill_normal(eps_, model_.action_dim(), b.size());
    tape_actor_.reset(actor_mask_);
    auto [loss, log_prob] = actor_loss(tape_actor_, model_.store, b, eps_, model_.alpha());
    if (config_.bc_weight > 0 && b.demo_begin < b.size())
      loss = loss + scale(bc_loss(tape_actor_, model_.store, b), T(config_.bc_weight));
    tape_actor_.backward(loss);
    if (actor_gradient_hook_) actor_gradient_hook_(model_.store);
    report_.record(streams::actor, model_.store);
    actor_adam_->step(model_.store);
    const double entropy = -double(log_prob.value().mean());

    tape_temperature_.reset(temperature_mask_);
    const Var<T> alpha = softplus(tape_temperature_.param(model_.store, model_.temperature_param()));
    tape_temperature_.backward(scale(alpha, T(entropy - config_.target_entropy)));
    report_.record(streams::temperature, model_.store);
    temperature_adam_->step(model_.store);

    stats.actor_loss = double(loss.value()(0, 0));
    stats.entropy = entropy;
    stats.q_mean = last_q_mean_;
  }

  // Draws a fresh symmetric batch (with augmentation) into the learner's own batch.
  const Batch<T>& sample(const ReplayBuffer& online, const ReplayBuffer& demo, Eigen::Index online_begin = 0) {
    sample_symmetric(online, demo, batch_, rng_, online_begin);
    for (std::size_t c = 0; c < crops_.size(); ++c) {
      crops_[c].apply(batch_.image[c], rng_);
      crops_[c].apply(batch_.next_image[c], rng_);
    }
    return batch_;
  }

  // Checkpoint form: parameters, the three optimisers and the sampling generator.
  void save(CheckpointWriter& w) const {
    add_params(w, model_.store);
    add_adam(w, streams::critic, *critic_adam_, model_.store);
    add_adam(w, streams::actor, *actor_adam_, model_.store);
    add_adam(w, streams::temperature, *temperature_adam_, model_.store);
    std::ostringstream rng;
    rng << rng_;
    w.meta()["learner_rng"] = rng.str();
  }
  void stage_restore(const CheckpointReader& r, CheckpointRestore& restore) {
    stage_params(restore, model_.store);
    stage_adam(restore, streams::critic, *critic_adam_, model_.store);
    stage_adam(restore, streams::actor, *actor_adam_, model_.store);
    stage_adam(restore, streams::temperature, *temperature_adam_, model_.store);
    std::mt19937_64 rng;
    std::istringstream in(json_get<std::string>(r.meta(), "learner_rng", "checkpoint meta"));
    in >> rng;
    if (in.fail()) throw std::runtime_error("checkpoint meta: learner_rng is not a generator state");
    restore.on_commit([this, rng] { rng_ = rng; });
  }

  // Called after the actor loss's backward pass and before its Adam step, with the gradients in
  // the store: a regulariser with a closed-form gradient (EWC) adds it here.
  void set_actor_gradient_hook(std::function<void(ParamStore<T>&)> hook) { actor_gradient_hook_ = std::move(hook); }

  ActorCritic<T>& model() { return model_; }
  const ActorCritic<T>& model() const { return model_; }
  // The batch the last update drew (after step(): the actor's).
  const Batch<T>& last_batch() const { return batch_; }
  const RlpdConfig& config() const { return config_; }
  const RoutingReport& routing_report() const { return report_; }
  // The threads the updates run on (nullptr with threads = 1), for other streams' tapes.
  ThreadPool* pool() const { return pool_.get(); }
  std::mt19937_64& rng() { return rng_; }
  Adam<T>& critic_adam() { return *critic_adam_; }
  Adam<T>& actor_adam() { return *actor_adam_; }
  Adam<T>& temperature_adam() { return *temperature_adam_; }

 private:
  static Var<T> view(Tape<T>& t, const Matrix<T>& m) { return t.view(m); }
  const std::vector<Var<T>>& images(Tape<T>& t, const std::vector<Matrix<T>>& imgs) { return t.views(imgs, image_vars_); }
  void fill_normal(Matrix<T>& m, Eigen::Index rows, Eigen::Index cols) {
    m.resize(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = T(normal_(rng_));
  }

  RlpdConfig config_;
  std::unique_ptr<ThreadPool> pool_;
  ActorCritic<T> model_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_;
  GroupMask critic_mask_, actor_mask_, temperature_mask_;
  std::unique_ptr<Adam<T>> critic_adam_, actor_adam_, temperature_adam_;
  Tape<T> tape_target_, tape_critic_, tape_actor_, tape_temperature_;
  Batch<T> batch_;
  std::vector<RandomCrop<T>> crops_;
  Matrix<T> eps_, target_, bc_mask_;
  std::vector<Var<T>> image_vars_;
  RoutingReport report_;
  double last_q_mean_ = 0;
  double last_target_mean_ = 0, last_target_entropy_term_ = 0;
  std::function<void(ParamStore<T>&)> actor_gradient_hook_;
};

}  // namespace cider
