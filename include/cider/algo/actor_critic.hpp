#pragma once
// The networks every learner in cider shares, in named parameter groups:
//   encoder      shared adapter (state trunk, or camera embeddings + proprio)
//   actor        tanh-squashed Gaussian policy head
//   critic       ensemble of Q heads on concat(encoding, action)
//   temperature  rho, with alpha = softplus(rho)
//   encoder_target, critic_target   Polyak-averaged copies used in the TD target
// The deployable policy is encoder + actor.

#include "cider/nn/critic.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"
#include "cider/routing/gradient_router.hpp"

#include <cmath>
#include <random>

namespace cider {

namespace groups {
inline const std::string encoder_target = "encoder_target";
inline const std::string critic_target = "critic_target";
}  // namespace groups

struct ActorCriticConfig {
  int state_features = 64;    // proprio width when cameras are present
  int trunk_features = 256;   // state-only encoder width
  int image_features = 256;
  int num_masks = 8;
  MlpConfig actor_trunk{{256, 256}, true, Activation::Tanh, 0};
  double log_std_min = -20.0;
  double log_std_max = 2.0;
  int critic_members = 2;
  MlpConfig critic_mlp{{256, 256}, true, Activation::Tanh, 1};
  double init_temperature = 0.01;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("state_features", c.state_features, Range::closed(0, kMaxWidth));  // 0: the state passes through
    v.number("trunk_features", c.trunk_features, Range::closed(0, kMaxWidth));
    v.number("image_features", c.image_features, Range::closed(1, kMaxWidth));
    v.number("num_masks", c.num_masks, Range::closed(1, 1024));
    v.section("actor", c.actor_trunk);
    v.number("log_std_min", c.log_std_min, Range::closed(-100, 100));
    v.number("log_std_max", c.log_std_max, Range::closed(-100, 100));
    v.require(c.log_std_min < c.log_std_max, "log_std_min must be below log_std_max");
    v.number("critic_members", c.critic_members, Range::closed(1, 1024));
    v.section("critic", c.critic_mlp);
    v.number("init_temperature", c.init_temperature, Range::left_open(0, 1e6));
  }
  void validate(const std::string& where = "ActorCriticConfig") const { check_config(*this, where); }
};

template <class T>
class ActorCritic {
 public:
  ActorCritic(const ObservationSpec& spec, int action_dim, const ActorCriticConfig& config, std::uint64_t seed)
      : spec_(spec), action_dim_(action_dim), config_(config) {
    config.validate("ActorCritic");
    std::mt19937_64 rng(seed);
    EncoderConfig ec;
    ec.state_dim = spec.state_dim;
    ec.cameras = spec.cameras;
    ec.state_features = config.state_features;
    ec.trunk_features = config.trunk_features;
    ec.image_features = config.image_features;
    ec.num_masks = config.num_masks;
    encoder = Encoder<T>(store, groups::encoder, ec, rng);
    PolicyConfig pc;
    pc.trunk = config.actor_trunk;
    pc.action_dim = action_dim;
    pc.log_std_min = config.log_std_min;
    pc.log_std_max = config.log_std_max;
    policy = GaussianPolicy<T>(store, groups::actor, encoder.out_features(), pc, rng);
    CriticConfig cc{config.critic_members, config.critic_mlp};
    critic = CriticEnsemble<T>(store, groups::critic, encoder.out_features(), action_dim, cc, rng);
    temperature_ = store.add(groups::temperature, "rho", 1, 1);
    store.value(temperature_)(0, 0) = T(std::log(std::expm1(config.init_temperature)));
    encoder_target = Encoder<T>(store, groups::encoder_target, ec, rng);
    critic_target = CriticEnsemble<T>(store, groups::critic_target, encoder.out_features(), action_dim, cc, rng);
    sync_targets();
  }

  // Copies the online encoder and critic into their targets.
  void sync_targets() {
    store.copy_values(store.require_group(groups::encoder), store.require_group(groups::encoder_target));
    store.copy_values(store.require_group(groups::critic), store.require_group(groups::critic_target));
  }

  T alpha() const {
    const T rho = store.value(temperature_)(0, 0);
    return rho > T(20) ? rho : std::log1p(std::exp(rho));
  }
  const ParamRef& temperature_param() const { return temperature_; }
  const ObservationSpec& spec() const { return spec_; }
  int action_dim() const { return action_dim_; }
  const ActorCriticConfig& config() const { return config_; }

  ParamStore<T> store;
  Encoder<T> encoder, encoder_target;
  GaussianPolicy<T> policy;
  CriticEnsemble<T> critic, critic_target;

 private:
  ObservationSpec spec_;
  int action_dim_;
  ActorCriticConfig config_;
  ParamRef temperature_;
};

}  // namespace cider
