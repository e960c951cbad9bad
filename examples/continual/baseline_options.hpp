#pragma once
// The driver's settings for the baselines beyond RunConfig: the "ewc" and "offline" sections of
// its JSON configuration (next to the RunConfig fields). Everything else the baselines
// share with the online methods, as in the paper: the networks, the batch size and Adam of
// cfg.rlpd, DisCoRL's distillation batch, Adam, loss and task sampling, the evaluation sets.

#include "cider/core/fields_json.hpp"
#include "cider/continual/ewc.hpp"
#include "cider/baselines/td3bc.hpp"

// The "offline" section.
struct OfflineOptions {
  long long bc_steps = 10000;          // gradient steps per task
  long long rl_steps = 256000;         // TD3+BC and offline SAC: critic updates per task
  long long discorl_steps = 125000;
  long long loss_log_interval = 1000;  // gradient steps per loss-curve point and progress line
  cider::Td3BcConfig td3bc;
  bool discorl_warm_start = false;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    using cider::Range;
    v.number("bc_steps", c.bc_steps, Range::closed(1, cider::kMaxSteps));
    v.number("rl_steps", c.rl_steps, Range::closed(1, cider::kMaxSteps));
    v.number("discorl_steps", c.discorl_steps, Range::closed(1, cider::kMaxSteps));
    v.number("loss_log_interval", c.loss_log_interval, Range::closed(0, cider::kMaxSteps));
    v.section("td3bc", c.td3bc);
    v.value("discorl_warm_start", c.discorl_warm_start);
  }
};

struct BaselineOptions {
  cider::EwcConfig ewc;  // the "ewc" section
  OfflineOptions offline;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.section("ewc", c.ewc);
    v.section("offline", c.offline);
  }
  void validate(const std::string& where = "BaselineOptions") const { cider::check_config(*this, where); }
};

// --preset quick: offline budgets that suit 64-wide networks on PointReach, Fisher batches of 128.
// DisCoRL keeps the paper's 125k distillation steps: on the six Bullet tasks 3000 steps left the
// student at 49.8% and 125k reach 95.8% (docs/results.md), a few minutes on one core.
inline BaselineOptions quick_baseline_options() {
  BaselineOptions o;
  o.ewc.fisher.batch = 128;
  o.offline.bc_steps = 2000;
  o.offline.rl_steps = 2000;
  return o;
}

inline cider::json ewc_json(const BaselineOptions& o) { return cider::write_fields(o.ewc); }
inline cider::json offline_json(const BaselineOptions& o) { return cider::write_fields(o.offline); }

// Overrides the fields present in the "ewc" and "offline" members of `config` (either may be
// absent) and removes those members, leaving the RunConfig fields. `source` (the file
// name) prefixes errors, as in continual_config_from_json.
inline BaselineOptions take_baseline_options(cider::json& config, BaselineOptions o, const std::string& source) {
  const std::string path = source.empty() ? "config" : source + ": config";
  cider::json sections = cider::json::object();
  for (const char* key : {"ewc", "offline"})
    if (config.contains(key)) {
      sections[key] = config[key];
      config.erase(key);
    }
  cider::read_config(sections, path, o);
  o.validate(path);
  return o;
}
