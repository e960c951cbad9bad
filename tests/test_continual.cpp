#include <doctest/doctest.h>

#include "cider/continual/continual_loop.hpp"
#include "cider/continual/methods.hpp"
#include "cider/env/point_reach.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <iostream>
#include <map>

using namespace cider;

namespace {


ContinualConfig small_config() {
  ContinualConfig c;
  c.rlpd = test::small_rlpd();
  c.trainer.max_env_steps = 2000;
  c.trainer.eval_interval = 250;
  c.trainer.eval_episodes = 20;
  c.trainer.log_interval = 0;
  c.archive.capacity = 2000;
  c.eval_sets = 2;
  c.eval_episodes = 20;
  return c;
}

// CIDER with batches of 128 (its targets kept from each task's hand-over, or the paper's), or Finetune.
ContinualMethod<float> small_method(bool distill, bool targets_at_hand_over = false) {
  TeacherDistillationConfig d;
  d.batch = 128;
  d.targets_at_hand_over = targets_at_hand_over;
  return distill ? methods::cider<float>(d) : methods::finetune<float>();
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

}  // namespace

TEST_CASE("on three conflicting PointReach tasks Finetune forgets and Interactive Distillation keeps every task") {
  test::TempDir dir("cider_continual");
  std::map<std::string, std::vector<StageResult>> runs;
  for (const bool distill : {false, true}) {
    PointReachTasks family(3);
    ContinualLoop<float> method(family.tasks(), small_method(distill), small_config(), 3, dir.path / (distill ? "id" : "finetune"), nullptr);
    runs[distill ? "id" : "finetune"] = method.run();
  }
  for (const auto& [name, stages] : runs) {
    std::cerr << name << ":";
    for (std::size_t k = 0; k < stages.size(); ++k) {
      std::cerr << " stage" << k << "[";
      for (const auto& sets : stages[k].eval_sets) std::cerr << " " << mean(sets);
      std::cerr << " ]";
    }
    std::cerr << "\n";
  }
  const auto& ft = runs["finetune"];
  const auto& id = runs["id"];
  // Every task was learned when it was trained (S[k][k] high) by both methods.
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(mean(ft[k].eval_sets[k]) >= 0.8);
    CHECK(mean(id[k].eval_sets[k]) >= 0.8);
  }
  // Finetune: some earlier task drops by at least 40 points by the end.
  double worst_drop = 0;
  for (std::size_t i = 0; i < 2; ++i) worst_drop = std::max(worst_drop, mean(ft[i].eval_sets[i]) - mean(ft[2].eval_sets[i]));
  CHECK(worst_drop >= 0.4);
  // Interactive Distillation: every earlier task within 10 points of its success when learned, at every later stage.
  for (std::size_t i = 0; i < 2; ++i)
    for (std::size_t k = i + 1; k < 3; ++k) {
      INFO("task " << i << " at stage " << k);
      CHECK(mean(id[k].eval_sets[i]) >= mean(id[i].eval_sets[i]) - 0.1);
    }
  CHECK(id[1].retention_updates > 0);
  CHECK(ft[1].retention_updates == 0);
  // The drift from the teacher is measured on every earlier archive, and only when distilling.
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(id[k].drift.size() == k);
    CHECK(ft[k].drift.empty());
    for (double kl : id[k].drift) CHECK((kl >= 0 && kl < 1.0));
  }
}

TEST_CASE("an interrupted continual run resumes after its last completed stage and continues identically") {
  test::TempDir dir("cider_continual_resume");
  for (const bool anchored : {false, true}) {  // the teacher's targets rebuilt, or kept from the earlier stages
    INFO("targets_at_hand_over: " << anchored);
    ContinualConfig cfg = small_config();
    cfg.trainer.max_env_steps = 600;
    const std::filesystem::path root = dir.path / (anchored ? "anchored" : "latest");
    std::vector<StageResult> straight;
    {
      PointReachTasks family(3);
      ContinualLoop<float> method(family.tasks(), small_method(true, anchored), cfg, 4, root / "straight", nullptr);
      straight = method.run();
    }
    {
      PointReachTasks family(3);
      auto two = family.tasks();
      two.pop_back();  // the run "stops" after two stages
      ContinualLoop<float> method(two, small_method(true, anchored), cfg, 4, root / "interrupted", nullptr);
      method.run();
    }
    PointReachTasks family(3);
    ContinualLoop<float> resumed(family.tasks(), small_method(true, anchored), cfg, 4, root / "interrupted", nullptr);
    const auto& results = resumed.run();
    REQUIRE(results.size() == 3);
    CHECK(resumed.archives().size() == 3);
    for (std::size_t k = 0; k < 3; ++k) {
      INFO("stage " << k);
      CHECK(results[k].training.env_steps == straight[k].training.env_steps);
      CHECK(results[k].eval_sets == straight[k].eval_sets);
      CHECK(results[k].retention_updates == straight[k].retention_updates);
      CHECK(results[k].drift == straight[k].drift);
    }
    ContinualLoop<float> wrong_seed(family.tasks(), small_method(true, anchored), cfg, 5, root / "interrupted", nullptr);
    CHECK_THROWS_WITH_AS(wrong_seed.run(), doctest::Contains("another seed"), std::runtime_error);
  }
}

TEST_CASE("Finetune+Replay mixes every old transition into the replay buffer; scratch restarts the policy") {
  test::TempDir dir("cider_continual_replay");
  ContinualConfig cfg = small_config();
  cfg.archive.capacity = 0;  // unbounded: all old transitions
  cfg.trainer.max_env_steps = 300;
  cfg.trainer.stop_on_success = false;
  PointReachTasks family(3);
  ContinualLoop<float> method(family.tasks(), methods::replay<float>(), cfg, 6, dir.path / "replay", nullptr);
  std::vector<long long> online_sizes, old_sizes;
  StageHooks<float> hooks;
  hooks.after_training = [&](ContinualLoop<float>& m, std::size_t, OnlineTrainer<float>& trainer) {
    long long old = 0;
    for (const Archive& a : m.archives().archives()) old += a.transitions.size();
    old_sizes.push_back(old);
    online_sizes.push_back(trainer.online().size());
  };
  method.set_hooks(hooks);
  const auto& results = method.run();
  REQUIRE(online_sizes.size() == 3);
  for (std::size_t k = 0; k < 3; ++k) CHECK(online_sizes[k] == old_sizes[k] + results[k].training.env_steps);
  CHECK(old_sizes[2] > old_sizes[1]);
  // Each archive holds only its own task's transitions (online + demonstrations).
  for (std::size_t k = 0; k < 3; ++k)
    CHECK(method.archives()[k].transitions.size() ==
          results[k].training.env_steps + results[k].training.demonstration_transitions);

  ContinualConfig scratch = small_config();
  scratch.trainer.max_env_steps = 100;
  scratch.scratch_stage = 1;
  PointReachTasks family2(2);
  ContinualLoop<float> s(family2.tasks(), methods::finetune<float>(), scratch, 7, dir.path / "scratch", nullptr);
  std::vector<VectorX<float>> actor_at_start;
  StageHooks<float> h;
  h.before_stage = [&](ContinualLoop<float>& m, std::size_t) {
    actor_at_start.push_back(m.learner().model().store.values(m.learner().model().store.require_group(groups::actor)));
  };
  s.set_hooks(h);
  s.run();
  ActorCritic<float> fresh(family2.envs[0]->observation_spec(), 2, scratch.rlpd.model, derive_seed(7, seed_streams::stage_initialisation, 1));
  CHECK(actor_at_start[1] == fresh.store.values(fresh.store.require_group(groups::actor)));
}

namespace {
// Of the learner's last batch (the actor's), how many online columns are copies of a preloaded row
// of the stage's buffer (rows [0, preloaded)) and how many of a row after them (a column matches a
// row by state and action: the policy's actions are continuous, so no two rows share both).
std::pair<int, int> actor_rows(ContinualLoop<float>& m, OnlineTrainer<float>& trainer) {
  const Eigen::Index preloaded = m.method().replay->preload_size(m.archives());  // the stage's archives: tasks < k
  const Batch<float>& b = m.learner().last_batch();
  const ReplayBuffer& online = trainer.online();
  int old_rows = 0, own_rows = 0;
  for (Eigen::Index j = 0; j < b.demo_begin; ++j)
    for (Eigen::Index i = 0; i < online.size(); ++i)
      if (online.states().col(i) == b.state.col(j) && online.actions().col(i) == b.action.col(j)) {
        (i < preloaded ? old_rows : own_rows) += 1;
        break;
      }
  return {old_rows, own_rows};
}
}  // namespace

TEST_CASE("Finetune+Replay without replay to the actor: the critics learn from the old tasks' rows, the actor's RL loss only from its own") {
  test::TempDir dir("cider_continual_replay_actor");
  ContinualConfig cfg = small_config();
  cfg.archive.capacity = 0;
  cfg.trainer.max_env_steps = 300;
  cfg.trainer.stop_on_success = false;
  const auto run = [&](bool to_actor, std::vector<std::pair<int, int>>& seen, std::vector<VectorX<float>>& actors) {
    ArchiveReplayConfig replay;
    replay.to_actor = to_actor;
    PointReachTasks family(2);
    ContinualLoop<float> method(family.tasks(), methods::replay<float>(replay), cfg, 6, dir.path / (to_actor ? "all" : "own"), nullptr);
    StageHooks<float> hooks;
    hooks.after_training = [&](ContinualLoop<float>& m, std::size_t, OnlineTrainer<float>& trainer) {
      seen.push_back(actor_rows(m, trainer));
      const ParamStore<float>& store = m.learner().model().store;
      actors.push_back(store.values(store.require_group(groups::actor)));
    };
    method.set_hooks(hooks);
    method.run();
  };
  std::vector<std::pair<int, int>> all_seen, own_seen;
  std::vector<VectorX<float>> all, own;
  run(true, all_seen, all);
  run(false, own_seen, own);
  REQUIRE(own_seen.size() == 2);
  CHECK(own[0] == all[0]);  // nothing preloaded in stage 0: the same run
  CHECK(own[1] != all[1]);
  CHECK(all_seen[1].first > 0);  // the actor's batch is the critics': old rows too
  CHECK(own_seen[1].first == 0);
  CHECK(own_seen[1].second > 0);
  CHECK(own_seen[1].second == all_seen[1].first + all_seen[1].second);  // every online column found
}

TEST_CASE("archive.policy_episodes: the handed-over policy's deterministic episodes lead the archive whole, the rest is the reservoir's") {
  test::TempDir dir("cider_continual_policy_episodes");
  ContinualConfig cfg = small_config();
  cfg.trainer.max_env_steps = 400;
  cfg.archive.capacity = 300;
  cfg.archive.policy_episodes = 3;
  PointReachTasks family(1);
  const int max_steps = family.envs[0]->max_episode_steps();
  REQUIRE(3 * max_steps <= 300);
  ContinualLoop<float> method(family.tasks(), methods::finetune<float>(), cfg, 8, dir.path / "run", nullptr);
  method.run();  // one stage: the learner is still the policy handed over when the archive was made
  const ReplayBuffer& archive = method.archives()[0].transitions;
  CHECK(archive.size() == 300);
  const ActorCritic<float>& m = method.learner().model();
  PolicyRunner<float> runner(m.encoder, m.policy, m.store);
  Env& env = *family.envs[0];
  Eigen::Index column = 0;
  for (int e = 0; e < 3; ++e) {
    Observation o = env.reset(derive_seed(derive_seed(8, seed_streams::stage_policy_episodes, 0), seed_streams::evaluation, std::uint64_t(e)));
    for (bool done = false; !done; ++column) {
      REQUIRE(column < archive.size());
      INFO("episode " << e << ", column " << column);
      CHECK(archive.states().col(column) == o.state);
      const Vector action = runner.act(o, true);
      CHECK(archive.actions().col(column) == action.cwiseMax(-1.f).cwiseMin(1.f));
      const StepResult s = env.step(action);
      CHECK(archive.next_states().col(column) == s.observation.state);
      CHECK(bool(archive.terminated()(column)) == s.terminated);
      done = s.terminated || s.truncated;
      o = s.observation;
    }
  }
  CHECK(column < 300);  // the reservoir's selection of the stage's own data fills the rest

  ContinualConfig too_many = cfg;
  too_many.archive.policy_episodes = 300 / max_steps + 1;
  PointReachTasks family2(1);
  CHECK_THROWS_WITH_AS(ContinualLoop<float>(family2.tasks(), methods::finetune<float>(), too_many, 8, dir.path / "too_many", nullptr),
                       doctest::Contains("may not fit in archive.capacity"), std::invalid_argument);
  too_many.archive.policy_episodes = -1;
  CHECK_THROWS_WITH_AS(too_many.validate(), doctest::Contains("policy_episodes"), std::invalid_argument);
}

TEST_CASE("targets_at_hand_over: each task's targets stay those of the policy that handed it over; by default the teacher is the previous stage's policy") {
  test::TempDir dir("cider_continual_anchored");
  for (const bool anchored : {false, true}) {
    INFO("targets_at_hand_over: " << anchored);
    ContinualConfig cfg = small_config();
    cfg.trainer.max_env_steps = 300;
    cfg.trainer.stop_on_success = false;
    PointReachTasks family(3);
    ContinualLoop<float> loop(family.tasks(), small_method(true, anchored), cfg, 9, dir.path / (anchored ? "anchored" : "latest"), nullptr);
    std::vector<std::vector<Matrix<float>>> means;  // per stage k >= 1: the cached targets of tasks < k
    StageHooks<float> hooks;
    hooks.before_stage = [&](ContinualLoop<float>& m, std::size_t k) {
      if (k == 0) return;
      const auto& retention = dynamic_cast<const TeacherDistillation<float>&>(*m.method().retention);
      std::vector<Matrix<float>> stage;
      for (const auto& t : retention.teacher_cache().tasks()) stage.push_back(t.mean);
      means.push_back(stage);
    };
    loop.set_hooks(hooks);
    loop.run();
    REQUIRE(means.size() == 2);
    REQUIRE(means[0].size() == 1);
    REQUIRE(means[1].size() == 2);
    CHECK((means[1][0] == means[0][0]) == anchored);
  }
}
