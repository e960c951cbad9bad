#pragma once
// The drivers' online methods by name. One row per method: what it sets in the configuration on
// top of the preset, and how it builds its parts (methods.hpp) and observers from the final
// configuration. cider_continual and the Python module both choose their methods here, so one
// name means one method everywhere.

#include "baseline_options.hpp"
#include "run_config.hpp"
#include "cider/baselines/offline.hpp"
#include "cider/continual/methods.hpp"

#include <functional>
#include <memory>
#include <string>
#include <vector>

// A method as the stage loop runs it: its parts and the loop's observers.
struct MethodRun {
  cider::ContinualMethod<float> method;
  cider::StageHooks<float> hooks;
};

struct OnlineMethod {
  std::string name;
  // What the method sets before the user's overrides (--config, the flags); may be empty.
  std::function<void(RunConfig&)> settings;
  std::function<MethodRun(const RunConfig&, const BaselineOptions&)> build;
  // The sections of BaselineOptions the method reads, for the run's recorded config; may be empty.
  std::function<cider::json(const BaselineOptions&)> options_json;

  // The settings, and RunConfig's description of the method's parts (distill, replay_old).
  void configure(RunConfig& c, const BaselineOptions& o) const {
    if (settings) settings(c);
    const MethodRun parts = build(c, o);
    c.distill = bool(parts.method.retention);
    c.replay_old = bool(parts.method.replay);
  }
  cider::json recorded_options(const BaselineOptions& o) const { return options_json ? options_json(o) : cider::json::object(); }
};

inline const std::vector<OnlineMethod>& online_methods() {
  using namespace cider;
  static const std::vector<OnlineMethod> table = {
      {"cider", {}, [](const RunConfig& c, const BaselineOptions&) { return MethodRun{methods::cider<float>(c.distillation), {}}; }, {}},
      {"finetune", {}, [](const RunConfig&, const BaselineOptions&) { return MethodRun{methods::finetune<float>(), {}}; }, {}},
      {"replay", [](RunConfig& c) { c.loop.archive.capacity = 0; },  // every old transition
       [](const RunConfig& c, const BaselineOptions&) { return MethodRun{methods::replay<float>(c.replay), {}}; }, {}},
      {"ewc", {}, [](const RunConfig&, const BaselineOptions& o) { return MethodRun{methods::ewc<float>(o.ewc), {}}; },
       [](const BaselineOptions& o) { return json{{"ewc", ewc_json(o)}}; }},
      // Independent single-task learners that also save every stage's transitions (the offline
      // methods' data) and policy.
      {"experts",
       [](RunConfig& c) {
         c.loop.scratch_every_stage = true;
         c.loop.archive.capacity = 0;
         c.loop.archive.capacity_bytes = 0;
       },
       [](const RunConfig&, const BaselineOptions&) {
         return MethodRun{methods::finetune<float>(), expert_snapshot_hooks(std::make_shared<std::vector<PolicySnapshot<float>>>())};
       },
       {}},
  };
  return table;
}

// The row of `name`, or nullptr.
inline const OnlineMethod* find_online_method(const std::string& name) {
  for (const OnlineMethod& m : online_methods())
    if (m.name == name) return &m;
  return nullptr;
}

// "cider, finetune, replay, ewc, experts".
inline std::string online_method_names() {
  std::string names;
  for (const OnlineMethod& m : online_methods()) names += (names.empty() ? "" : ", ") + m.name;
  return names;
}
