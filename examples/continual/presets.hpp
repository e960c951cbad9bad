#pragma once
// The drivers' presets: what `--preset paper` and `--preset quick` set on top of the library's
// defaults (the paper's settings), per suite. cider_continual, cider_fleet and the Python module
// build their configurations here, so one name means one configuration everywhere.

#include "run_config.hpp"

#include <stdexcept>
#include <string>

// One preset. A zero size or budget keeps the library's value (256-wide networks, batches of 256,
// 30k env steps per stage, an evaluation every 1000 env steps, 5 evaluation sets per entry of S).
struct Preset {
  int width = 0;                        // the trunk's, the actor's and the critics' hidden widths
  int batch = 0;                        // RLPD's batch and the distillation batch
  long long steps = 0;                  // TrainerConfig::max_env_steps
  long long eval_interval = 0;          // TrainerConfig::eval_interval and log_interval
  int eval_sets = 0;                    // ContinualConfig::eval_sets
  double distill_ratio = 1;             // TeacherDistillationConfig::ratio (1: the paper's)
  bool stop_on_success = true;          // TrainerConfig::stop_on_success (the paper's: a stage ends at the criterion)
  bool restore_best_if_solved = false;  // TrainerConfig::restore_best_if_solved
  bool entropy_backup = true;           // RlpdConfig::entropy_backup (the paper's critic target)
  int policy_episodes = 0;              // ArchiveConfig::policy_episodes (0: the paper's archive)
  bool targets_at_hand_over = false;    // TeacherDistillationConfig::targets_at_hand_over (false: the paper's teacher)
};

inline cider::RlpdConfig with_preset(cider::RlpdConfig c, const Preset& p) {
  if (p.width > 0) {
    c.model.trunk_features = p.width;
    c.model.actor_trunk.hidden = {p.width, p.width};
    c.model.critic_mlp.hidden = {p.width, p.width};
  }
  if (p.batch > 0) c.batch_size = p.batch;
  c.entropy_backup = p.entropy_backup;
  return c;
}

inline RunConfig with_preset(RunConfig c, const Preset& p) {
  c.loop.rlpd = with_preset(c.loop.rlpd, p);
  if (p.batch > 0) c.distillation.batch = p.batch;
  if (p.steps > 0) c.loop.trainer.max_env_steps = p.steps;
  if (p.eval_interval > 0) c.loop.trainer.eval_interval = c.loop.trainer.log_interval = p.eval_interval;
  if (p.eval_sets > 0) c.loop.eval_sets = p.eval_sets;
  c.distillation.ratio = p.distill_ratio;
  c.loop.trainer.stop_on_success = p.stop_on_success;
  c.loop.trainer.restore_best_if_solved = p.restore_best_if_solved;
  c.loop.archive.policy_episodes = p.policy_episodes;
  c.distillation.targets_at_hand_over = p.targets_at_hand_over;
  return c;
}

// A suite's two presets.
struct SuitePresets {
  Preset paper, quick;

  const Preset& operator()(const std::string& name) const {
    if (name == "paper") return paper;
    if (name == "quick") return quick;
    throw std::invalid_argument("--preset must be paper or quick, not '" + name + "'");
  }
};

// PointReach: the paper's settings, and for quick 64-wide networks, batches of 128 and stages of
// 2000 env steps evaluated every 200 on 2 sets.
inline SuitePresets point_reach_presets() {
  SuitePresets s;
  s.quick.width = 64;
  s.quick.batch = 128;
  s.quick.steps = 2000;
  s.quick.eval_interval = 200;
  s.quick.eval_sets = 2;
  return s;
}

// The Bullet suites' paper preset: the paper's networks and one distillation update per RL
// update, every stage trained for its whole budget with its best evaluation handed over, and no
// entropy term in the critic's target (HIL-SERL's default). With these CIDER meets the paper's
// claim in five seeds (99.6 ± 0.8%); stopping at the criterion ended at 93.6 ± 2.9%, and 4
// distillation updates held the chip tray back (docs/results.md, docs/design.md).
//
// Their quick preset, the README's main job: the same but for 128-wide networks, stages of 10k
// env steps and 3 distillation updates per RL update (so 30k per stage, as many as the paper
// preset's); its RL is a third of the paper preset's and its networks a quarter of the
// multiply-adds, so a run takes minutes, not an hour. Each task's archive also holds 30 episodes
// of the policy that handed it over, and its distillation targets stay that policy's outputs:
// over five seeds 97.1 ± 1.7% (94.7 ± 4.7% without either), and in four other orders the
// forgetting of the earlier tasks falls from 8.7 to about 1 point (docs/results.md).
inline SuitePresets bullet_presets() {
  SuitePresets s;
  s.paper.stop_on_success = false;
  s.paper.restore_best_if_solved = true;
  s.paper.entropy_backup = false;
  s.quick = s.paper;
  s.quick.width = 128;
  s.quick.steps = 10000;
  s.quick.distill_ratio = 3;
  s.quick.policy_episodes = 30;
  s.quick.targets_at_hand_over = true;
  return s;
}
