#pragma once
// Task suites the continual driver can run: owned environments and operators, in a chosen order.

#include "cider/algo/interactive_distillation.hpp"
#include "cider/detail/config_reader.hpp"
#include "cider/env/point_reach.hpp"

#include <memory>
#include <sstream>

#ifdef CIDER_HAVE_BULLET
#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/task_env.hpp"
#include "cider_bullet/tasks.hpp"
#endif

// What one preset of a suite sets apart from the library's defaults (the paper's settings).
struct PresetSettings {
  double distill_ratio = 1;             // ContinualConfig::distill_ratio (1: the paper's)
  bool stop_on_success = true;          // TrainerConfig::stop_on_success (the paper's: a stage ends at the criterion)
  bool restore_best_if_solved = false;  // TrainerConfig::restore_best_if_solved
  bool entropy_backup = true;           // RlpdConfig::entropy_backup (the paper's critic target)
};

struct SuiteInfo {
  double target_entropy = -3.5;  // the paper's value for 6-D actions
  long long quick_budget = 2000;  // the quick preset's env steps per stage, evaluated every tenth
  int quick_eval_sets = 2;        // the quick preset's evaluation sets (of 20 episodes) per entry of S
  double extra_clearance_mm = 0;  // Bullet suites: added to every fit (cider_bullet::Fit)
  double bc_weight = 0;           // RlpdConfig::bc_weight of both presets (0: the paper's RLPD)
  PresetSettings paper, quick;
  cider::json operator_settings;  // Bullet suites: the scripted operators' takeover rules (for the report)

  const PresetSettings& preset(const std::string& name) const {
    if (name == "paper") return paper;
    if (name == "quick") return quick;
    throw std::invalid_argument("--preset must be paper or quick, not '" + name + "'");
  }
};

// The Bullet suites' behaviour-cloning weight. Without it the single-task policies swing between
// 0% and 100% from one evaluation to the next: far from the fixture the critic is flat, and the
// actor drifts away from the operator's motions where nothing pulls it back (docs/results.md).
constexpr double kBulletBcWeight = 1.0;

// The Bullet suites' quick preset: 4 distillation updates per RL update. With the paper's one, RL
// on a new task pulls the 64-wide actor off the earlier tasks faster than distillation brings it
// back: over five seeds CIDER ended at 54.6 ± 21.1% with 1 and at 73.8 ± 16.2% with 4, higher in
// every seed (docs/results.md).
inline PresetSettings bullet_quick_settings() {
  PresetSettings p;
  p.distill_ratio = 4;
  return p;
}

// The Bullet suites' paper preset: the paper's one distillation update per RL update, every stage
// trained for its whole budget with its best evaluation handed over, and no entropy term in the
// critic's target (HIL-SERL's default). With these CIDER meets the paper's claim in five seeds
// (99.6 ± 0.8%); stopping at the criterion ended at 93.6 ± 2.9%, and 4 distillation updates held
// the chip tray back (docs/results.md, docs/design.md).
inline PresetSettings bullet_paper_settings() {
  PresetSettings p;
  p.stop_on_success = false;
  p.restore_best_if_solved = true;
  p.entropy_backup = false;
  return p;
}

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
inline std::string suite_names() { return "point_reach | bullet | bullet_depth"; }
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
    s.info.quick_budget = 2000;
    for (int k = 0; k < num_tasks; ++k) {
      auto env = std::make_unique<cider::PointReach>(cider::point_reach_task(k, num_tasks), cider::PointReachConfig{},
                                                     "reach" + std::to_string(k));
      s.operators.push_back(std::make_unique<cider::PointReachOperator>(*env, 100 + std::uint64_t(k)));
      s.names.push_back(env->name());
      s.envs.push_back(std::move(env));
    }
#ifdef CIDER_HAVE_BULLET
  } else if (name == "bullet" || name == "bullet_depth") {
    // The six Bullet tasks in the paper's order; perception vector or 16x16 wrist depth image.
    s.info.target_entropy = -3.5;
    s.info.quick_budget = 30000;
    s.info.quick_eval_sets = 5;  // the paper's
    s.info.bc_weight = kBulletBcWeight;
    s.info.paper = bullet_paper_settings();
    s.info.quick = bullet_quick_settings();
    s.info.extra_clearance_mm = extra_clearance_mm < 0 ? kDefaultExtraClearanceMm : extra_clearance_mm;
    cider_bullet::Fit fit;
    fit.extra_clearance = s.info.extra_clearance_mm * 1e-3;
    cider_bullet::TaskEnvConfig ec;
    ec.mode = name == "bullet" ? cider_bullet::ObservationMode::perception : cider_bullet::ObservationMode::depth;
    cider_bullet::OperatorConfig rules;
    if (!operator_section.is_null()) cider::detail::read_config(operator_section, where, rules);
    cider::detail::check_config(rules, where);
    s.info.operator_settings = cider::detail::write_config(rules);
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
