#include <doctest/doctest.h>

#include "cider/algo/config_json.hpp"
#include "cider/autodiff/grad_check.hpp"
#include "cider/env/point_reach.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <filesystem>

using namespace cider;
using M = Matrix<double>;

namespace {

ObservationSpec spec_with_camera() { return ObservationSpec{3, {CameraSpec{"wrist", 1, 4, 4}}}; }

Observation make_obs(const ObservationSpec& spec, float v) {
  Observation o;
  o.state = Vector::Constant(spec.state_dim, v);
  for (const CameraSpec& c : spec.cameras) o.images.emplace_back(std::size_t(c.pixels()), std::uint8_t(int(v) % 256));
  return o;
}

// A tiny learner in double for exact checks.
RlpdConfig tiny_config() {
  RlpdConfig c;
  c.model.trunk_features = 5;
  c.model.state_features = 4;
  c.model.image_features = 3;
  c.model.num_masks = 2;
  c.model.actor_trunk.hidden = {6};
  c.model.critic_mlp.hidden = {5};
  c.batch_size = 8;
  c.augment_pad = 0;
  return c;
}

template <class T>
void fill_buffer(ReplayBuffer& buf, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  const ObservationSpec& spec = buf.spec();
  for (int i = 0; i < n; ++i) {
    Observation o = make_obs(spec, 0), next = make_obs(spec, 0);
    for (int d = 0; d < spec.state_dim; ++d) {
      o.state(d) = u(rng);
      next.state(d) = u(rng);
    }
    for (auto& img : o.images)
      for (auto& p : img) p = std::uint8_t(rng() % 256);
    next.images = o.images;
    Vector a(buf.action_dim());
    for (int d = 0; d < a.size(); ++d) a(d) = 0.9f * u(rng);
    buf.add(o, a, i % 3 == 0 ? 1.0 : 0.0, next, i % 3 == 0, i % 5 == 0, false);
  }
}

// Sets every critic's output layer to the constant `bias` (zero weights).
template <class T>
void make_critic_constant(ActorCritic<T>& m, const std::string& group, const std::vector<double>& bias) {
  auto& g = m.store.group_at(m.store.require_group(group));
  int member = 0;
  for (const auto& t : g.tensors) {
    if (t.name.find(".out.weight") != std::string::npos) m.store.value(ParamRef{m.store.require_group(group), t.offset, t.rows, t.cols}).setZero();
    if (t.name.find(".out.bias") != std::string::npos)
      m.store.value(ParamRef{m.store.require_group(group), t.offset, t.rows, t.cols}).setConstant(bias.at(member++));
  }
}

}  // namespace

TEST_CASE("replay buffer: ring capacity, fields kept apart, images scaled to [0, 1]") {
  const ObservationSpec spec = spec_with_camera();
  ReplayBuffer buf(spec, 2, 4);
  for (int i = 0; i < 6; ++i) {
    Vector a(2);
    a << float(i), -float(i);
    buf.add(make_obs(spec, float(i)), a * 0.1f, double(i), make_obs(spec, float(i + 1)), i == 4, i == 5, i == 3);
  }
  CHECK(buf.size() == 4);
  CHECK(buf.total_added() == 6);
  CHECK(buf.states()(0, 0) == 4.0f);  // slots 0 and 1 were overwritten by transitions 4 and 5
  CHECK(buf.states()(0, 2) == 2.0f);
  CHECK(buf.terminated()(0));
  CHECK_FALSE(buf.truncated()(0));
  CHECK(buf.truncated()(1));
  CHECK_FALSE(buf.terminated()(1));
  CHECK(buf.intervened()(3));
  Batch<float> b;
  b.resize(spec, 2, 1);
  buf.copy_into(b, 0, 0);
  CHECK(b.not_terminated(0, 0) == 0.0f);
  CHECK(b.reward(0, 0) == 4.0f);
  CHECK(b.next_state(0, 0) == 5.0f);
  CHECK(b.image[0](0, 0) == doctest::Approx(4.0 / 255.0));
  buf.copy_into(b, 0, 1);
  CHECK(b.not_terminated(0, 0) == 1.0f);  // truncation is not termination
  CHECK_THROWS_AS(buf.add(make_obs(ObservationSpec{2, {}}, 0), Vector::Zero(2), 0, make_obs(spec, 0), false, false, false),
                  std::invalid_argument);
  Observation bad = make_obs(spec, 0);
  bad.state(1) = NAN;
  CHECK_THROWS_WITH_AS(buf.add(bad, Vector::Zero(2), 0, make_obs(spec, 0), false, false, false),
                       doctest::Contains("NaN"), std::invalid_argument);
}

TEST_CASE("replay buffer: restoring into another capacity keeps every live transition, or refuses") {
  const ObservationSpec spec{3, {}};
  const auto fill = [&](ReplayBuffer& b, int n) {
    for (int i = 0; i < n; ++i) b.add(make_obs(spec, float(i)), Vector::Zero(2), 0, make_obs(spec, float(i + 1)), false, false, false);
  };
  const test::TempDir tmp("cider_ring");
  const auto dir = tmp.path / "ckpt";
  ReplayBuffer partial(spec, 2, 4), wrapped(spec, 2, 4);
  fill(partial, 3);
  fill(wrapped, 6);
  CHECK(wrapped.last_index() == 1);  // transition 5 went to slot 1
  wrapped.set_terminated(wrapped.last_index());
  CHECK(wrapped.terminated()(1));
  CHECK_THROWS_AS(wrapped.set_terminated(4), std::out_of_range);
  {
    CheckpointWriter w(dir);
    partial.save(w, "partial");
    wrapped.save(w, "wrapped");
    w.commit();
  }
  const CheckpointReader r(dir);
  ReplayBuffer bigger(spec, 2, 8);
  CheckpointRestore ok(r);
  bigger.stage_restore(r, ok, "partial");
  ok.commit();
  fill(bigger, 2);  // lands after the three restored transitions
  CHECK(bigger.size() == 5);
  CHECK(bigger.states()(0, 2) == 2.0f);
  CHECK(bigger.states()(0, 3) == 0.0f);
  CheckpointRestore refused(r);
  CHECK_THROWS_WITH(bigger.stage_restore(r, refused, "wrapped"), doctest::Contains("cannot be restored into capacity 8"));
  ReplayBuffer same(spec, 2, 4);
  CheckpointRestore again(r);
  same.stage_restore(r, again, "wrapped");
  again.commit();
  CHECK(same.states() == wrapped.states());
  CHECK(same.terminated() == wrapped.terminated());
}

TEST_CASE("symmetric sampling takes half the batch from each buffer, or all from the non-empty one") {
  const ObservationSpec spec{1, {}};
  ReplayBuffer online(spec, 1, 100), demo(spec, 1, 100);
  for (int i = 0; i < 50; ++i) {
    online.add(make_obs(spec, 1), Vector::Zero(1), 0, make_obs(spec, 1), false, false, false);
    demo.add(make_obs(spec, 2), Vector::Zero(1), 0, make_obs(spec, 2), false, false, true);
  }
  std::mt19937_64 rng(1);
  Batch<float> b;
  b.resize(spec, 1, 256);
  sample_symmetric(online, demo, b, rng);
  CHECK((b.state.array() == 1.0f).count() == 128);
  CHECK((b.state.array() == 2.0f).count() == 128);
  ReplayBuffer empty(spec, 1, 10);
  sample_symmetric(empty, demo, b, rng);
  CHECK((b.state.array() == 2.0f).count() == 256);
  CHECK_THROWS_AS(sample_symmetric(empty, empty, b, rng), std::logic_error);
}

TEST_CASE("the actor's batch can keep its online half to the rows after a preloaded prefix") {
  const ObservationSpec spec{1, {}};
  ReplayBuffer online(spec, 2, 100), demo(spec, 2, 100);
  for (int i = 0; i < 40; ++i) online.add(make_obs(spec, float(i)), Vector::Zero(2), 0, make_obs(spec, float(i)), false, false, false);
  for (int i = 0; i < 10; ++i) demo.add(make_obs(spec, -1), Vector::Zero(2), 0, make_obs(spec, -1), false, false, true);
  std::mt19937_64 rng(3);
  Batch<float> b;
  b.resize(spec, 2, 64);
  sample_symmetric(online, demo, b, rng, 30);
  CHECK(b.demo_begin == 32);
  CHECK(b.state.leftCols(32).minCoeff() >= 30.0f);
  CHECK((b.state.rightCols(32).array() == -1.0f).all());
  sample_symmetric(online, demo, b, rng, 40);  // no row after the prefix yet: all from the demonstrations
  CHECK(b.demo_begin == 0);
  CHECK((b.state.array() == -1.0f).all());

  Rlpd<double> learner(spec, 2, tiny_config(), 5);
  learner.step(online, demo);
  const Eigen::Index half = learner.last_batch().demo_begin;
  REQUIRE(half > 0);
  CHECK(learner.last_batch().state.leftCols(half).minCoeff() < 30.0);  // the critics' batch: every row (4 online draws of 40 rows)
  for (int i = 0; i < 5; ++i) {
    learner.step(online, demo, 30);
    CHECK(learner.last_batch().state.leftCols(half).minCoeff() >= 30.0);
  }
  ReplayBuffer ring(spec, 2, 20);
  for (int i = 0; i < 25; ++i) ring.add(make_obs(spec, float(i)), Vector::Zero(2), 0, make_obs(spec, float(i)), false, false, false);
  CHECK(ring.wrapped());
  CHECK_THROWS_WITH_AS(learner.step(ring, demo, 10), doctest::Contains("wrapped"), std::logic_error);
  CHECK_NOTHROW(learner.step(ring, demo));
}

TEST_CASE("TD target and critic loss equal the hand computation with constant critics") {
  const ObservationSpec spec{3, {}};
  RlpdConfig cfg = tiny_config();
  cfg.entropy_backup = false;
  cfg.gamma = 0.9;
  Rlpd<double> learner(spec, 2, cfg, 7);
  make_critic_constant(learner.model(), groups::critic_target, {0.5, 0.3});
  make_critic_constant(learner.model(), groups::critic, {0.2, -0.1});
  ReplayBuffer buf(spec, 2, 32);
  std::mt19937_64 rng(3);
  fill_buffer<double>(buf, 12, rng);
  Batch<double> b;
  b.resize(spec, 2, 12);
  for (int i = 0; i < 12; ++i) buf.copy_into(b, i, i);
  const M eps = M::Random(2, 12);
  const M y = learner.td_target(b, eps);
  for (int i = 0; i < 12; ++i) CHECK(y(0, i) == doctest::Approx(b.reward(0, i) + 0.9 * b.not_terminated(0, i) * 0.3));
  Tape<double> t;
  t.reset();
  const double loss = learner.critic_loss(t, learner.model().store, b, y).value()(0, 0);
  double expected = 0;
  for (int i = 0; i < 12; ++i) expected += (0.2 - y(0, i)) * (0.2 - y(0, i)) + (-0.1 - y(0, i)) * (-0.1 - y(0, i));
  CHECK(loss == doctest::Approx(expected / 24));

  // With the entropy backup the target drops by gamma * alpha * log pi(a'|s') on non-terminal steps.
  RlpdConfig with_backup = cfg;
  with_backup.entropy_backup = true;
  Rlpd<double> learner2(spec, 2, with_backup, 7);
  make_critic_constant(learner2.model(), groups::critic_target, {0.5, 0.3});
  const M y2 = learner2.td_target(b, eps);
  Tape<double> tp;
  const auto& m2 = learner2.model();
  const Var<double> z = m2.encoder.forward(tp, m2.store, tp.constant(b.next_state));
  const M logp = m2.policy.sample(tp, m2.store, z, tp.constant(eps)).log_prob.value();
  for (int i = 0; i < 12; ++i)
    CHECK(y2(0, i) == doctest::Approx(b.reward(0, i) + 0.9 * b.not_terminated(0, i) * (0.3 - m2.alpha() * logp(0, i))));
}

TEST_CASE("a step's stats report its TD targets' mean and the part the entropy backup adds to it") {
  const ObservationSpec spec{3, {}};
  RlpdConfig off = tiny_config();
  off.critic_actor_ratio = 1;  // the one critic update of a step sees the initial parameters in both learners
  off.entropy_backup = false;
  RlpdConfig on = off;
  on.entropy_backup = true;
  ReplayBuffer buf(spec, 2, 32);
  std::mt19937_64 rng(5);
  fill_buffer<double>(buf, 16, rng);
  Rlpd<double> without(spec, 2, off, 9), with(spec, 2, on, 9);
  const RlpdStats a = without.step(buf, buf), b = with.step(buf, buf);
  CHECK(a.target_entropy_term == 0);
  CHECK(b.target_entropy_term != 0);
  // Same batch, same a' and same target critics: the targets differ by exactly the entropy term.
  CHECK(b.target_mean - a.target_mean == doctest::Approx(b.target_entropy_term).epsilon(1e-9));
  CHECK(a.target_mean != 0);
}

TEST_CASE("actor loss is alpha * mean(log pi) - min Q, and the temperature moves against the entropy gap") {
  const ObservationSpec spec{3, {}};
  Rlpd<double> learner(spec, 2, tiny_config(), 8);
  make_critic_constant(learner.model(), groups::critic, {0.4, 0.7});
  ReplayBuffer buf(spec, 2, 32);
  std::mt19937_64 rng(4);
  fill_buffer<double>(buf, 16, rng);
  const double alpha_before = learner.model().alpha();
  const Batch<double>& b = learner.sample(buf, buf);
  RlpdStats stats;
  learner.actor_and_temperature_update(b, stats);
  CHECK(stats.actor_loss == doctest::Approx(-alpha_before * stats.entropy - 0.4));
  // Target entropy -3.5 against a 2-D policy of entropy ~ -1 or more: H > target, so alpha shrinks.
  CHECK(stats.entropy > -3.5);
  CHECK(learner.model().alpha() < alpha_before);
  CHECK(alpha_before == doctest::Approx(0.01));
}

TEST_CASE("behaviour cloning: the demonstration columns' squared action error, its gradient, and the actor loss it joins") {
  const ObservationSpec spec{3, {}};
  RlpdConfig cfg = tiny_config();
  cfg.bc_weight = 0.7;
  Rlpd<double> learner(spec, 2, cfg, 11);
  make_critic_constant(learner.model(), groups::critic, {0.4, 0.7});
  ReplayBuffer online(spec, 2, 32), demo(spec, 2, 32);
  std::mt19937_64 rng(12);
  fill_buffer<double>(online, 16, rng);
  fill_buffer<double>(demo, 16, rng);
  const Batch<double>& b = learner.sample(online, demo);
  REQUIRE(b.demo_begin == 4);  // batch 8: the second half from the demonstrations
  const auto& m = learner.model();
  Tape<double> t;
  const M mode = m.policy.mode(t, m.store, m.encoder.forward(t, m.store, t.constant(b.state))).value();
  double expected = 0;
  for (Eigen::Index j = b.demo_begin; j < b.size(); ++j) expected += (mode.col(j) - b.action.col(j)).squaredNorm();
  expected /= double(b.size() - b.demo_begin);
  t.reset();
  CHECK(learner.bc_loss(t, learner.model().store, b).value()(0, 0) == doctest::Approx(expected));

  auto& store = learner.model().store;
  const GroupMask actor_mask = cfg.routing.mask(streams::actor, store);
  const GradCheckResult r = check_param_gradient(store, actor_mask, [&](Tape<double>& tape, ParamStore<double>& s) {
    return learner.bc_loss(tape, s, b);
  });
  INFO(r.worst);
  CHECK(r.ok);

  // The update's actor loss is RLPD's plus bc_weight times the term (constant critics: -0.4).
  const double alpha = m.alpha();
  RlpdStats stats;
  learner.actor_and_temperature_update(b, stats);
  CHECK(stats.actor_loss == doctest::Approx(-alpha * stats.entropy - 0.4 + 0.7 * expected));

  // Repeated updates on this batch pull the deterministic actions towards the recorded ones.
  for (int i = 0; i < 200; ++i) learner.actor_and_temperature_update(b, stats);
  t.reset();
  CHECK(learner.bc_loss(t, learner.model().store, b).value()(0, 0) < 0.5 * expected);

  // An all-online batch has no demonstration columns: the term is zero.
  const Batch<double>& online_only = learner.sample(online, ReplayBuffer(spec, 2, 4));
  CHECK(online_only.demo_begin == online_only.size());
  t.reset();
  CHECK(learner.bc_loss(t, learner.model().store, online_only).value()(0, 0) == 0.0);
}

TEST_CASE("composed critic and actor losses match finite differences, with images") {
  const ObservationSpec spec = spec_with_camera();
  RlpdConfig cfg = tiny_config();
  Rlpd<double> learner(spec, 2, cfg, 9);
  ReplayBuffer buf(spec, 2, 32);
  std::mt19937_64 rng(5);
  fill_buffer<double>(buf, 8, rng);
  Batch<double> b;
  b.resize(spec, 2, 8);
  for (int i = 0; i < 8; ++i) buf.copy_into(b, i, i);
  const M eps = M::Random(2, 8);
  const M y = learner.td_target(b, eps);
  auto& store = learner.model().store;
  const GroupMask critic_mask = cfg.routing.mask(streams::critic, store);
  const GradCheckResult rc = check_param_gradient(store, critic_mask, [&](Tape<double>& t, ParamStore<double>& s) {
    return learner.critic_loss(t, s, b, y);
  });
  INFO(rc.worst);
  CHECK(rc.ok);
  const GroupMask actor_and_encoder = GradientRouter::preset("both").mask(streams::actor, store);
  const GradCheckResult ra = check_param_gradient(store, actor_and_encoder, [&](Tape<double>& t, ParamStore<double>& s) {
    return learner.actor_loss(t, s, b, eps, 0.05).first;
  });
  INFO(ra.worst);
  CHECK(ra.ok);
}

TEST_CASE("the actor stream leaves the encoder alone under default routing and updates it under 'both'") {
  const ObservationSpec spec{3, {}};
  for (const char* preset : {"default", "both"}) {
    RlpdConfig cfg = tiny_config();
    cfg.routing = GradientRouter::preset(preset);
    Rlpd<double> learner(spec, 2, cfg, 10);
    ReplayBuffer buf(spec, 2, 32);
    std::mt19937_64 rng(6);
    fill_buffer<double>(buf, 16, rng);
    auto& store = learner.model().store;
    const int enc = store.require_group(groups::encoder), critic = store.require_group(groups::critic);
    const VectorX<double> enc_before = store.values(enc), critic_before = store.values(critic);
    RlpdStats stats;
    learner.actor_and_temperature_update(learner.sample(buf, buf), stats);
    CHECK(store.values(critic) == critic_before);
    if (std::string(preset) == "default") {
      CHECK(store.values(enc) == enc_before);
      CHECK(learner.routing_report().norm(streams::actor, groups::encoder) == 0.0);
    } else {
      CHECK(store.values(enc) != enc_before);
      CHECK(learner.routing_report().norm(streams::actor, groups::encoder) > 0.0);
    }
    CHECK(learner.routing_report().norm(streams::actor, groups::actor) > 0.0);
  }
}

TEST_CASE("RLPD config: JSON round trip, paper defaults, unknown fields rejected") {
  const RlpdConfig d;
  CHECK(d.gamma == 0.96);
  CHECK(d.tau == 0.005);
  CHECK(d.adam.lr == 3e-4);
  CHECK(d.batch_size == 256);
  CHECK(d.critic_actor_ratio == 2);
  CHECK(d.target_entropy == -3.5);
  CHECK(d.model.init_temperature == 0.01);
  CHECK(d.model.critic_members == 2);
  json j = to_json(d);
  j["gamma"] = 0.9;
  j["model"]["actor"]["hidden"] = {32, 16};
  j["routing"] = "frozen";
  const RlpdConfig back = rlpd_config_from_json(j);
  CHECK(back.gamma == 0.9);
  CHECK(back.model.actor_trunk.hidden == std::vector<int>{32, 16});
  CHECK(back.routing == GradientRouter::preset("frozen"));
  const RlpdConfig partial = rlpd_config_from_json(json{{"routing", {{"distill", {"actor"}}}}});
  CHECK(partial.routing == GradientRouter::preset("frozen"));  // only the distill row changed
  CHECK_THROWS_WITH_AS(rlpd_config_from_json(json{{"routing", {{"distill", "actor"}}}}), doctest::Contains("rlpd.routing"),
                       std::invalid_argument);
  CHECK(to_json(rlpd_config_from_json(to_json(d))) == to_json(d));
  CHECK_THROWS_WITH_AS(rlpd_config_from_json(json{{"gama", 0.9}}), doctest::Contains("unknown field 'gama'"), std::runtime_error);
  CHECK_THROWS_WITH_AS(rlpd_config_from_json(json{{"gamma", "high"}}), doctest::Contains("gamma"), std::runtime_error);
  CHECK_THROWS_AS(rlpd_config_from_json(json{{"gamma", 2.0}}), std::invalid_argument);
  const TrainerConfig t = trainer_config_from_json(to_json(TrainerConfig{}));
  CHECK(t.demonstrations == 15);
  CHECK_THROWS_AS(trainer_config_from_json(json{{"eval_episodes", 0}}), std::invalid_argument);
}

namespace {
// The small-problem learner used in CI: PointReach with 64-wide networks.
struct ReachRun {
  PointReach env{point_reach_task(0, 3)};
  PointReachOperator op;
  Rlpd<float> learner;
  OnlineTrainer<float> trainer;
  static RlpdConfig config() { return test::small_rlpd(); }
  ReachRun(std::uint64_t seed, TrainerConfig tc)
      : op(env, derive_seed(seed, seed_streams::point_reach_operator, 0)), learner(env.observation_spec(), 2, config(), seed), trainer(env, &op, learner, tc, seed, nullptr) {}
};
TrainerConfig reach_trainer(long long steps) {
  TrainerConfig tc;
  tc.max_env_steps = steps;
  tc.eval_interval = 250;
  tc.eval_episodes = 20;
  tc.log_interval = 0;
  return tc;
}
}  // namespace

TEST_CASE("RLPD learns PointReach to >= 90% deterministic success within 1500 env steps on 3 of 3 seeds") {
  for (std::uint64_t seed : {1, 2, 3}) {
    ReachRun run(seed, reach_trainer(1500));
    const TrainerState& s = run.trainer.run();
    INFO("seed " << seed << " final eval " << (s.curve.empty() ? -1.0 : s.curve.back().success));
    CHECK(s.solved);
    CHECK(s.curve.back().success >= 0.9);
    CHECK(s.solved_at <= 1500);
    CHECK(s.interventions > 0);
    CHECK(run.trainer.demo().size() >= s.interventions);  // interventions are stored as demonstrations too
  }
}

TEST_CASE("without learner steps the same loop stays far below the criterion") {
  TrainerConfig tc = reach_trainer(1500);
  tc.learner_steps_per_env_step = 0;
  ReachRun run(1, tc);
  const TrainerState& s = run.trainer.run();
  CHECK_FALSE(s.solved);
  double best = 0;
  for (const EvalPoint& p : s.curve) best = std::max(best, p.success);
  CHECK(best < 0.3);
}

TEST_CASE("resuming from a checkpoint continues exactly as an uninterrupted run") {
  const test::TempDir tmp("cider_resume");
  const auto dir = tmp.path / "ckpt";
  TrainerConfig straight = reach_trainer(500);
  straight.stop_on_success = false;
  ReachRun reference(4, straight);
  reference.trainer.run();

  TrainerConfig first_half = straight;
  first_half.max_env_steps = 240;
  first_half.checkpoint_dir = dir.string();
  {
    ReachRun interrupted(4, first_half);
    interrupted.trainer.run();
  }
  ReachRun resumed(4, straight);
  resumed.trainer.resume(dir.string());
  CHECK(resumed.trainer.state().env_steps >= 240);
  CHECK(resumed.trainer.state().env_steps < 500);
  resumed.trainer.run();
  CHECK(resumed.trainer.state().env_steps == reference.trainer.state().env_steps);
  CHECK(resumed.trainer.state().episodes == reference.trainer.state().episodes);
  CHECK(resumed.trainer.state().interventions == reference.trainer.state().interventions);
  const auto& a = reference.learner.model().store;
  const auto& b = resumed.learner.model().store;
  for (int g = 0; g < a.num_groups(); ++g) {
    INFO("group " << a.group_at(g).name);
    CHECK(a.values(g) == b.values(g));
  }
  CHECK(reference.trainer.online().states().leftCols(reference.trainer.online().size()) ==
        resumed.trainer.online().states().leftCols(resumed.trainer.online().size()));
}

TEST_CASE("a run that misses the criterion hands over its best evaluated parameters, also after a resume") {
  const test::TempDir tmp("cider_best");
  const auto dir = tmp.path / "ckpt";
  TrainerConfig tc = reach_trainer(1500);
  tc.success_streak = 1000;  // never met: every run ends by the budget, right after an evaluation (1500 = 6 x 250)
  tc.checkpoint_dir = dir.string();
  ReachRun run(1, tc);
  run.trainer.run();
  const TrainerState s = run.trainer.state();
  REQUIRE(s.best_at >= 0);
  CHECK(s.best_success >= 0.9);  // the learner reaches it within 1500 steps (test above)
  auto& store = run.learner.model().store;
  std::vector<VectorX<float>> handed_over;
  for (int g = 0; g < store.num_groups(); ++g) handed_over.push_back(store.values(g));

  // Spoil the actor and evaluate: the best is still the earlier evaluation.
  store.values(store.require_group(groups::actor)).setZero();
  CHECK(run.trainer.evaluate_now() < s.best_success);
  run.trainer.save(dir.string());
  ReachRun resumed(1, tc);
  resumed.trainer.resume(dir.string());
  for (ReachRun* r : {&run, &resumed}) {
    r->trainer.run();  // no budget left: it only hands over
    CHECK(r->trainer.state().restored_best);
    for (int g = 0; g < store.num_groups(); ++g) CHECK(r->learner.model().store.values(g) == handed_over[std::size_t(g)]);
  }

  tc.restore_best = false;
  tc.checkpoint_dir.clear();
  ReachRun plain(1, tc);
  plain.trainer.run();
  plain.learner.model().store.values(store.require_group(groups::actor)).setZero();
  plain.trainer.evaluate_now();
  plain.trainer.run();
  CHECK_FALSE(plain.trainer.state().restored_best);
  CHECK(plain.learner.model().store.values(store.require_group(groups::actor)).isZero());
}

TEST_CASE("restore_best_if_solved: a run trained on past the criterion hands over its best evaluation, not its last") {
  for (const bool if_solved : {false, true}) {
    CAPTURE(if_solved);
    TrainerConfig tc = reach_trainer(1500);
    tc.stop_on_success = false;  // trains on past the criterion (the same run as the test above)
    tc.success_streak = 1;
    tc.restore_best_if_solved = if_solved;
    ReachRun run(1, tc);
    run.trainer.run();
    const TrainerState s = run.trainer.state();
    REQUIRE(s.solved);
    REQUIRE_FALSE(s.restored_best);  // its last evaluation was its best
    auto& store = run.learner.model().store;
    std::vector<VectorX<float>> at_best;
    for (int g = 0; g < store.num_groups(); ++g) at_best.push_back(store.values(g));
    // a swing below the best after the criterion, then the end of the run
    store.values(store.require_group(groups::actor)).setZero();
    CHECK(run.trainer.evaluate_now() < s.best_success);
    run.trainer.run();
    CHECK(run.trainer.state().restored_best == if_solved);
    if (if_solved)
      for (int g = 0; g < store.num_groups(); ++g) CHECK(store.values(g) == at_best[std::size_t(g)]);
    else
      CHECK(store.values(store.require_group(groups::actor)).isZero());
  }
}

TEST_CASE("a Polyak-averaged policy follows its recursion, is what evaluations see and what a run hands over, and resumes exactly") {
  TrainerConfig tc = reach_trainer(300);
  tc.stop_on_success = false;
  tc.restore_best = false;
  tc.policy_average = 0.05;
  ReachRun run(2, tc);
  auto& store = run.learner.model().store;
  const int encoder = store.require_group(groups::encoder), actor = store.require_group(groups::actor);
  const int critic = store.require_group(groups::critic);
  VectorX<float> expected_encoder = store.values(encoder), expected_actor = store.values(actor), last_actor, last_critic;
  run.trainer.set_after_learner_step([&] {  // runs before the trainer's own average update
    expected_encoder += 0.05f * (store.values(encoder) - expected_encoder);
    expected_actor += 0.05f * (store.values(actor) - expected_actor);
    last_actor = store.values(actor);
    last_critic = store.values(critic);
  });
  run.trainer.run();
  REQUIRE(run.trainer.state().learner_steps > 100);
  CHECK((store.values(encoder) - expected_encoder).cwiseAbs().maxCoeff() < 1e-6f);
  CHECK((store.values(actor) - expected_actor).cwiseAbs().maxCoeff() < 1e-6f);
  CHECK((last_actor - expected_actor).cwiseAbs().maxCoeff() > 1e-4f);  // the average is not the trained policy
  CHECK(store.values(critic) == last_critic);                            // the critic is not averaged

  // Evaluations see the average: with the trained actor spoiled, an evaluation still scores what
  // the handed-over (average) parameters score, and the trained actor stays as it was.
  const VectorX<float> handed_over = store.values(actor);
  const double deployed_success = run.trainer.evaluate_now();
  store.values(actor).setZero();
  CHECK(run.trainer.evaluate_now() == deployed_success);
  CHECK(store.values(actor).isZero());
  CHECK(deployed_success > 0.5);

  // Rate 1: the average is the trained policy, and the run is the plain one.
  TrainerConfig one = reach_trainer(300);
  one.stop_on_success = false;
  one.restore_best = false;
  TrainerConfig plain_config = one;
  one.policy_average = 1;
  ReachRun with_rate_one(2, one), plain(2, plain_config);
  with_rate_one.trainer.run();
  plain.trainer.run();
  for (int g = 0; g < store.num_groups(); ++g)
    CHECK(with_rate_one.learner.model().store.values(g) == plain.learner.model().store.values(g));
  CHECK(with_rate_one.trainer.state().curve.back().success == plain.trainer.state().curve.back().success);

  // Interrupted and resumed: the same parameters as the run straight through.
  const test::TempDir tmp("cider_average");
  TrainerConfig first_part = tc;
  first_part.max_env_steps = 140;
  first_part.checkpoint_dir = (tmp.path / "ckpt").string();
  {
    ReachRun interrupted(2, first_part);
    interrupted.trainer.run();
  }
  ReachRun resumed(2, tc);
  resumed.trainer.resume(first_part.checkpoint_dir);
  resumed.trainer.run();
  CHECK(resumed.learner.model().store.values(actor) == handed_over);
  CHECK(resumed.learner.model().store.values(encoder) == run.learner.model().store.values(encoder));

  // A checkpoint written without averaging cannot continue with it.
  TrainerConfig unaveraged = first_part;
  unaveraged.policy_average = 0;
  unaveraged.checkpoint_dir = (tmp.path / "plain").string();
  {
    ReachRun written(2, unaveraged);
    written.trainer.run();
  }
  ReachRun refused(2, tc);
  CHECK_THROWS_WITH_AS(refused.trainer.resume(unaveraged.checkpoint_dir), doctest::Contains("holds no averaged policy"), std::runtime_error);
}
