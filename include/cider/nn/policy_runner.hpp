#pragma once
// Batch-1 inference for a robot's control loop: encoder + policy on one observation, deterministic
// (tanh of the mean) or stochastic (a fresh sample). Keeps its own tapes and buffers, so after the
// first call act() allocates nothing. Holds references: the modules and store must outlive it.

#include "cider/core/env.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"

#include <random>

namespace cider {

template <class T>
class PolicyRunner {
 public:
  PolicyRunner(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, const ParamStore<T>& store,
               std::uint64_t seed = 0)
      : encoder_(encoder), policy_(policy), store_(store), rng_(seed) {}

  const VectorX<T>& act(const Observation& obs, bool deterministic) {
    const EncoderConfig& cfg = encoder_.config();
    if (obs.state.size() != cfg.state_dim)
      throw std::invalid_argument("PolicyRunner: observation has " + std::to_string(obs.state.size()) +
                                  " state entries, encoder expects " + std::to_string(cfg.state_dim));
    if (obs.images.size() != cfg.cameras.size())
      throw std::invalid_argument("PolicyRunner: observation has " + std::to_string(obs.images.size()) +
                                  " images, encoder expects " + std::to_string(cfg.cameras.size()));
    // One tape per mode: each keeps the node shapes of its own graph, so alternating modes allocates nothing.
    Tape<T>& tape = deterministic ? deterministic_tape_ : stochastic_tape_;
    tape.reset();
    state_ = obs.state.template cast<T>();
    images_.resize(obs.images.size());
    image_vars_.resize(obs.images.size());
    for (std::size_t i = 0; i < obs.images.size(); ++i) {
      const auto& img = obs.images[i];
      if (static_cast<int>(img.size()) != cfg.cameras[i].pixels())
        throw std::invalid_argument("PolicyRunner: camera '" + cfg.cameras[i].name + "' image has wrong size");
      images_[i].resize(static_cast<Eigen::Index>(img.size()));
      for (std::size_t p = 0; p < img.size(); ++p) images_[i](static_cast<Eigen::Index>(p)) = T(img[p]) / T(255);
      image_vars_[i] = tape.view(images_[i].data(), images_[i].size(), 1);
    }
    const Var<T> features = encoder_.forward(tape, store_, tape.view(state_.data(), state_.size(), 1), image_vars_);
    if (deterministic) {
      action_ = policy_.mode(tape, store_, features).value();
    } else {
      noise_.resize(policy_.action_dim());
      for (Eigen::Index i = 0; i < noise_.size(); ++i) noise_(i) = T(normal_(rng_));
      action_ = policy_.sample(tape, store_, features, tape.view(noise_.data(), noise_.size(), 1)).action.value();
    }
    return action_;
  }

  void seed(std::uint64_t s) { rng_.seed(s); }

  // act(observation, deterministic) as the float Vector an Env takes: what evaluate() and the
  // archived episodes run.
  Vector deterministic_action(const Observation& obs) { return Vector(act(obs, true).template cast<float>()); }

 private:
  const Encoder<T>& encoder_;
  const GaussianPolicy<T>& policy_;
  const ParamStore<T>& store_;
  Tape<T> deterministic_tape_, stochastic_tape_;
  VectorX<T> state_, noise_, action_;
  std::vector<VectorX<T>> images_;
  std::vector<Var<T>> image_vars_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_;
};

}  // namespace cider
