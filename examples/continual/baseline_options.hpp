#pragma once
// The driver's settings for the baselines beyond ContinualConfig: the "ewc" and "offline" sections
// of its JSON configuration (next to the ContinualConfig fields). Everything else the baselines
// share with the online methods, as in the paper: the networks, the batch size and Adam of
// cfg.rlpd, DisCoRL's distillation batch, Adam, loss and task sampling, the evaluation sets.

#include "cider/detail/config_reader.hpp"
#include "cider/losses/ewc.hpp"
#include "cider/losses/td3bc.hpp"

struct BaselineOptions {
  double ewc_lambda = 1.0;
  cider::FisherConfig fisher;      // 1000 minibatches of 256 states
  long long bc_steps = 10000;      // gradient steps per task
  long long rl_steps = 256000;     // TD3+BC and offline SAC: critic updates per task
  long long discorl_steps = 125000;
  long long loss_log_interval = 1000;  // gradient steps per loss-curve point and progress line
  cider::Td3BcConfig td3bc;
  bool discorl_warm_start = false;

  void validate() const {
    fisher.validate();
    td3bc.validate();
    if (!(ewc_lambda >= 0)) throw std::invalid_argument("ewc.lambda must be non-negative");
    if (bc_steps <= 0 || rl_steps <= 0 || discorl_steps <= 0 || loss_log_interval < 0)
      throw std::invalid_argument("offline: the step counts must be positive and loss_log_interval non-negative");
  }
};

// --preset quick: offline budgets that suit 64-wide networks on PointReach, Fisher batches of 128.
inline BaselineOptions quick_baseline_options() {
  BaselineOptions o;
  o.fisher.batch = 128;
  o.bc_steps = 2000;
  o.rl_steps = 2000;
  o.discorl_steps = 3000;
  return o;
}

inline cider::json ewc_json(const BaselineOptions& o) {
  return {{"lambda", o.ewc_lambda}, {"fisher_minibatches", o.fisher.minibatches}, {"fisher_batch", o.fisher.batch}};
}

inline cider::json offline_json(const BaselineOptions& o) {
  return {{"bc_steps", o.bc_steps},
          {"rl_steps", o.rl_steps},
          {"discorl_steps", o.discorl_steps},
          {"loss_log_interval", o.loss_log_interval},
          {"td3bc", {{"alpha", o.td3bc.alpha}, {"policy_noise", o.td3bc.policy_noise}, {"noise_clip", o.td3bc.noise_clip},
                     {"policy_delay", o.td3bc.policy_delay}}},
          {"discorl_warm_start", o.discorl_warm_start}};
}

// Overrides the fields present in the "ewc" and "offline" members of `config` (either may be
// absent) and removes those members, leaving the ContinualConfig fields.
inline BaselineOptions take_baseline_options(cider::json& config, BaselineOptions o, const std::string& where) {
  using cider::detail::ConfigReader;
  if (config.contains("ewc")) {
    ConfigReader(config["ewc"], where + ".ewc")
        .read("lambda", o.ewc_lambda)
        .read("fisher_minibatches", o.fisher.minibatches)
        .read("fisher_batch", o.fisher.batch)
        .finish();
    config.erase("ewc");
  }
  if (config.contains("offline")) {
    ConfigReader(config["offline"], where + ".offline")
        .read("bc_steps", o.bc_steps)
        .read("rl_steps", o.rl_steps)
        .read("discorl_steps", o.discorl_steps)
        .read("loss_log_interval", o.loss_log_interval)
        .nested("td3bc", [&](const cider::json& v, const std::string& w) {
          ConfigReader(v, w)
              .read("alpha", o.td3bc.alpha)
              .read("policy_noise", o.td3bc.policy_noise)
              .read("noise_clip", o.td3bc.noise_clip)
              .read("policy_delay", o.td3bc.policy_delay)
              .finish();
        })
        .read("discorl_warm_start", o.discorl_warm_start)
        .finish();
    config.erase("offline");
  }
  o.validate();
  return o;
}
