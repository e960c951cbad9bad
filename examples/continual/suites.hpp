#pragma once
// Task suites the continual driver can run: owned environments and operators, in a chosen order.

#include "cider/continual/continual_method.hpp"
#include "cider/core/fields_json.hpp"
#include "cider/env/point_reach.hpp"
#include "presets.hpp"

#include <memory>
#include <sstream>

#ifdef CIDER_HAVE_BULLET
#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/task_env.hpp"
#include "cider_bullet/tasks.hpp"
#endif

struct SuiteInfo {
  double target_entropy = -3.5;  // the paper's value for 6-D actions
  double extra_clearance_mm = 0;  // Bullet suites: added to every fit (cider_bullet::Fit)
  double bc_weight = 0;           // RlpdConfig::bc_weight of both presets (0: the paper's RLPD)
  SuitePresets presets;            // --preset paper and quick (presets.hpp)
  cider::json operator_settings;  // Bullet suites: the scripted operators' takeover rules (for the report)
};

// The Bullet suites' behaviour-cloning weight. Without it the single-task policies swing between
// 0% and 100% from one evaluation to the next: far from the fixture the critic is flat, and the
// actor drifts away from the operator's motions where nothing pulls it back (docs/results.md).
constexpr double kBulletBcWeight = 1.0;

// The Bullet suites' default extra clearance: the tight fits (0.2-1 mm per side, no lead-ins) are
// not learned by the single-task learner within the protocol's budgets (docs/results.md).
constexpr double kDefaultExtraClearanceMm = 1.2;

struct Suite {
  SuiteInfo info;
  std::vector<int> order;
  std::vector<std::unique_ptr<cider::Env>> envs;
  std::vector<std::unique_ptr<cider::Operator>> operators;
  std::vector<std::string> names;

  std::vector<cider::ContinualTask> tasks() const {
    std::vector<cider::ContinualTask> t;
    for (int i : order) t.push_back({names[std::size_t(i)], envs[std::size_t(i)].get(), operators[std::size_t(i)].get()});
    return t;
  }
};

#ifdef CIDER_HAVE_BULLET
inline std::string suite_names() { return "point_reach | bullet | bullet_depth | bullet_pixels"; }
#else
inline std::string suite_names() { return "point_reach (this build has no Bullet)"; }
#endif

inline std::vector<int> parse_order(const std::string& text, int n) {
  std::vector<int> order;
  if (text.empty()) {
    for (int i = 0; i < n; ++i) order.push_back(i);
    return order;
  }
  std::stringstream in(text);
  std::vector<bool> seen(std::size_t(n), false);
  for (std::string item; std::getline(in, item, ',');) {
    int i = -1;
    try {
      i = std::stoi(item);
    } catch (const std::exception&) {
      throw std::invalid_argument("--order: '" + item + "' is not a task index");
    }
    if (i < 0 || i >= n || seen[std::size_t(i)])
      throw std::invalid_argument("--order: index " + item + " is out of range [0, " + std::to_string(n) + ") or repeated");
    seen[std::size_t(i)] = true;
    order.push_back(i);
  }
  if (order.empty()) throw std::invalid_argument("--order lists no task");
  return order;  // a subset is allowed: the run covers only the listed tasks, in that order
}

// extra_clearance_mm < 0 picks the suite's default; the PointReach suite accepts only the default.
// `operator_section` (null: the defaults) overrides fields of the Bullet suites' scripted
// operators (cider_bullet::OperatorConfig::fields); `where` names it in errors.
inline Suite make_suite(const std::string& name, int num_tasks, const std::string& order, double extra_clearance_mm = -1,
                        const cider::json& operator_section = nullptr, const std::string& where = "config.operator") {
  Suite s;
  if (name == "point_reach") {
    if (extra_clearance_mm > 0) throw std::invalid_argument("--clearance-mm applies to the Bullet suites only");
    if (!operator_section.is_null()) throw std::invalid_argument(where + " applies to the Bullet suites only");
    s.info.target_entropy = -1.0;  // 2-D actions
    s.info.presets = point_reach_presets();
    for (int k = 0; k < num_tasks; ++k) {
      auto env = std::make_unique<cider::PointReach>(cider::point_reach_task(k, num_tasks), cider::PointReachConfig{},
                                                     "reach" + std::to_string(k));
      s.operators.push_back(std::make_unique<cider::PointReachOperator>(*env, 100 + std::uint64_t(k)));
      s.names.push_back(env->name());
      s.envs.push_back(std::move(env));
    }
#ifdef CIDER_HAVE_BULLET
  } else if (name == "bullet" || name == "bullet_depth" || name == "bullet_pixels") {
    // The six Bullet tasks in the paper's order; perception vector, 16x16 wrist depth image or two
    // 64x64 wrist RGB views.
    s.info.target_entropy = -3.5;
    s.info.bc_weight = kBulletBcWeight;
    s.info.presets = bullet_presets();
    s.info.extra_clearance_mm = extra_clearance_mm < 0 ? kDefaultExtraClearanceMm : extra_clearance_mm;
    cider_bullet::Fit fit;
    fit.extra_clearance = s.info.extra_clearance_mm * 1e-3;
    cider_bullet::TaskEnvConfig ec;
    ec.mode = name == "bullet"         ? cider_bullet::ObservationMode::perception
              : name == "bullet_depth" ? cider_bullet::ObservationMode::depth
                                       : cider_bullet::ObservationMode::rgb;
    cider_bullet::OperatorConfig rules;
    if (!operator_section.is_null()) cider::read_config(operator_section, where, rules);
    cider::check_config(rules, where);
    s.info.operator_settings = cider::write_fields(rules);
    std::uint64_t k = 0;
    for (const cider_bullet::TaskSpec& spec : cider_bullet::all_tasks(fit)) {
      auto env = std::make_unique<cider_bullet::TaskEnv>(spec, ec);
      cider_bullet::OperatorConfig oc = rules;
      oc.seed = 200 + k++;
      s.operators.push_back(std::make_unique<cider_bullet::ScriptedOperator>(*env, oc));
      s.names.push_back(env->name());
      s.envs.push_back(std::move(env));
    }
#endif
  } else {
    throw std::invalid_argument("unknown suite '" + name + "' (" + suite_names() + ")");
  }
  s.order = parse_order(order, int(s.envs.size()));
  return s;
}
