#include <doctest/doctest.h>

#include "cider/continual/methods.hpp"
#include "cider/baselines/expert_run.hpp"
#include "cider/baselines/offline.hpp"
#include "cider/baselines/offline_report.hpp"
#include "cider/autodiff/grad_check.hpp"
#include "cider/env/point_reach.hpp"
#include "point_reach_family.hpp"
#include "test_util.hpp"

#include <chrono>
#include <iostream>

using namespace cider;
using test::small_rlpd;
using M = Matrix<double>;

namespace {

M random_matrix(Eigen::Index r, Eigen::Index c, unsigned seed, double lo, double hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  M m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = u(rng);
  return m;
}

// A tiny architecture for exact checks in double.
ActorCriticConfig tiny_model() {
  ActorCriticConfig c;
  c.trunk_features = 5;
  c.actor_trunk.hidden = {6};
  c.critic_mlp.hidden = {5};
  return c;
}
RlpdConfig tiny_rlpd() {
  RlpdConfig c;
  c.model = tiny_model();
  c.batch_size = 8;
  c.augment_pad = 0;
  return c;
}


Observation state_obs(const Vector& s) {
  Observation o;
  o.state = s;
  return o;
}

// n random transitions; action = action_of(state), the given intervened flag. With a cue, state
// coordinates 4 and 5 are cue + small noise (a task marker like PointReach's).
template <class F>
ReplayBuffer synthetic_buffer(int state_dim, int action_dim, int n, unsigned seed, F&& action_of, bool intervened = false,
                              float cue = NAN) {
  ReplayBuffer buf(ObservationSpec{state_dim, {}}, action_dim, n);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int i = 0; i < n; ++i) {
    Vector s(state_dim), next(state_dim);
    for (int d = 0; d < state_dim; ++d) {
      s(d) = u(rng);
      next(d) = u(rng);
    }
    if (!std::isnan(cue))
      for (int d = 4; d < 6; ++d) s(d) = next(d) = cue + 0.02f * u(rng);
    const Vector a = action_of(s, rng);
    buf.add(state_obs(s), a, i % 7 == 0 ? 1.0 : 0.0, state_obs(next), i % 7 == 0, false, intervened);
  }
  return buf;
}
Vector random_action(const Vector&, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-0.9f, 0.9f);
  Vector a(2);
  a << u(rng), u(rng);
  return a;
}

// Sets every member of a critic group to the constant `bias` (zero output weights).
template <class T>
void make_critic_constant(ActorCritic<T>& m, const std::string& group, double bias) {
  const int g = m.store.require_group(group);
  for (const auto& t : m.store.group_at(g).tensors) {
    const ParamRef ref{g, t.offset, t.rows, t.cols};
    if (t.name.find(".out.weight") != std::string::npos) m.store.value(ref).setZero();
    if (t.name.find(".out.bias") != std::string::npos) m.store.value(ref).setConstant(T(bias));
  }
}

ParamRef tensor_ref(const ParamStore<double>& store, const std::string& group, const std::string& name) {
  const int g = store.require_group(group);
  for (const auto& t : store.group_at(g).tensors)
    if (t.name == name) return ParamRef{g, t.offset, t.rows, t.cols};
  throw std::invalid_argument("no tensor " + name);
}

double mean_of(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}


OfflineRunConfig quick_eval() {
  OfflineRunConfig r;
  r.eval_sets = 1;
  r.eval_episodes = 2;
  r.loss_log_interval = 0;
  return r;
}

}  // namespace

TEST_CASE("BC NLL equals -log of the squashed Gaussian density, and its gradient matches finite differences") {
  const M mu = random_matrix(3, 5, 1, -1, 1), ls = random_matrix(3, 5, 2, -1.5, 0.3);
  M a = random_matrix(3, 5, 3, -0.95, 0.95);
  a(0, 0) = 1.0;  // saturated actions are clipped to +-(1 - 1e-6), not infinite
  a(1, 2) = -1.0;
  double expected = 0;
  for (int b = 0; b < 5; ++b)
    for (int d = 0; d < 3; ++d) {
      const double x = std::clamp(a(d, b), -(1 - 1e-6), 1 - 1e-6), u = std::atanh(x), s = std::exp(ls(d, b));
      expected += 0.5 * std::pow((u - mu(d, b)) / s, 2) + ls(d, b) + 0.5 * std::log(2 * M_PI) + std::log(1 - x * x);
    }
  Tape<double> t;
  const double nll = bc_nll(GaussianParams<double>{t.constant(mu), t.constant(ls)}, t.constant(a)).value()(0, 0);
  CHECK(std::isfinite(nll));
  CHECK(nll == doctest::Approx(expected / 5).epsilon(1e-9));
  const M a_inner = random_matrix(3, 5, 4, -0.9, 0.9);
  const GradCheckResult r = check_gradient(
      [&](Tape<double>& tp, const std::vector<Var<double>>& v) {
        return bc_nll(GaussianParams<double>{v[0], v[1]}, tp.constant(a_inner));
      },
      {mu, ls});
  INFO(r.worst);
  CHECK(r.ok);
}

TEST_CASE("BC on a toy dataset lowers the NLL and the mode approaches the demonstrated actions") {
  // Demonstrated action = 0.6 * tanh of two state coordinates: a smooth, learnable map into (-1, 1).
  auto demo = [](const Vector& s, std::mt19937_64&) {
    Vector a(2);
    a << 0.6f * std::tanh(2 * s(0)), -0.6f * std::tanh(2 * s(1));
    return a;
  };
  PointReach env(point_reach_task(0, 3), PointReachConfig{}, "toy");
  std::vector<Archive> data;
  data.push_back(Archive{"toy", synthetic_buffer(6, 2, 512, 5, demo, true), 512});
  SequentialBcConfig cfg;
  cfg.model = small_rlpd().model;
  cfg.batch = 128;
  cfg.run = quick_eval();
  SequentialBC<float> bc({{"toy", &env, nullptr}}, data, cfg, 1, nullptr);
  const ReplayBuffer& buf = data[0].transitions;
  const std::vector<Eigen::Index> idx = SequentialBC<float>::intervention_indices(buf);
  REQUIRE(idx.size() == 512);

  auto mode_error = [&] {
    ActorCritic<float>& m = bc.policy();
    Tape<float> t;
    const Matrix<float> states = buf.states().leftCols(buf.size());
    const Var<float> z = m.encoder.forward(t, m.store, t.constant(states));
    return double((m.policy.mode(t, m.store, z).value() - buf.actions().leftCols(buf.size())).cwiseAbs().mean());
  };
  const double error_before = mode_error();
  const double first = bc.update(buf, idx);
  double last = first;
  for (int s = 0; s < 1500; ++s) last = bc.update(buf, idx);
  const double error_after = mode_error();
  MESSAGE("BC NLL " << first << " -> " << last << ", mean |mode - action| " << error_before << " -> " << error_after);
  CHECK(last < first - 1.0);
  CHECK(error_after < 0.05);
  CHECK(error_after < 0.2 * error_before);

  std::vector<Archive> no_demos;
  no_demos.push_back(Archive{"toy", synthetic_buffer(6, 2, 16, 5, demo, false), 16});
  SequentialBC<float> bc2({{"toy", &env, nullptr}}, no_demos, cfg, 1, nullptr);
  CHECK_THROWS_WITH_AS(bc2.run(), doctest::Contains("no intervention"), std::invalid_argument);
}

TEST_CASE("EWC: the hook adds exactly 2 lambda/|theta| F (theta - theta*), the gradient of the penalty value") {
  const ObservationSpec spec{3, {}};
  ActorCritic<double> model(spec, 2, tiny_model(), 3);
  const ReplayBuffer data = synthetic_buffer(3, 2, 40, 7, random_action);
  const int actor = model.store.require_group(groups::actor);
  const VectorX<double> fisher = fisher_diagonal(model.encoder, model.policy, model.store, actor, {&data}, FisherConfig{50, 16}, 11);
  REQUIRE(fisher.size() == model.store.values(actor).size());
  CHECK((fisher.array() >= 0).all());
  CHECK(fisher.maxCoeff() > 0);
  CHECK(model.store.grads(actor).isZero());  // the estimate leaves the store's gradients as they were

  const double lambda = 0.7;
  EwcPenalty<double> penalty(lambda);
  const VectorX<double> anchor = model.store.values(actor);
  penalty.add_task(fisher, anchor);
  const auto hook = penalty.gradient_hook();
  hook(model.store);  // at theta = theta*: no gradient, no penalty
  CHECK(model.store.grads(actor).isZero());
  CHECK(penalty.last_value() == 0.0);

  std::mt19937_64 rng(2);
  std::normal_distribution<double> n(0, 0.1);
  for (Eigen::Index i = 0; i < anchor.size(); ++i) model.store.values(actor)(i) += n(rng);
  const VectorX<double> theta = model.store.values(actor);
  hook(model.store);
  const double c = 2 * lambda / double(theta.size());
  const VectorX<double>& g = model.store.grads(actor);
  bool exact = true;
  for (Eigen::Index i = 0; i < theta.size(); ++i) exact = exact && g(i) == c * fisher(i) * (theta(i) - anchor(i));
  CHECK(exact);
  double value = 0;
  for (Eigen::Index i = 0; i < theta.size(); ++i) value += fisher(i) * std::pow(theta(i) - anchor(i), 2);
  CHECK(penalty.last_value() == doctest::Approx(lambda / double(theta.size()) * value).epsilon(1e-12));
  for (Eigen::Index i = 0; i < theta.size(); i += 3) {
    VectorX<double> plus = theta, minus = theta;
    plus(i) += 1e-5;
    minus(i) -= 1e-5;
    const double fd = (penalty.value(plus) - penalty.value(minus)) / 2e-5;
    CHECK(g(i) == doctest::Approx(fd).epsilon(1e-6).scale(1e-6));
  }

  // A second task adds its own term; save/load round trip; bad sizes are refused.
  model.store.zero_grad(actor);
  const VectorX<double> fisher2 = 2 * fisher, anchor2 = anchor.array() + 0.05;
  penalty.add_task(fisher2, anchor2);
  hook(model.store);
  const VectorX<double> expected = c * (fisher.array() * (theta - anchor).array() + fisher2.array() * (theta - anchor2).array()).matrix();
  CHECK((model.store.grads(actor) - expected).cwiseAbs().maxCoeff() < 1e-15);
  test::TempDir dir("cider_ewc");
  penalty.save(dir / "ewc");
  EwcPenalty<double> loaded(lambda);
  loaded.load(dir / "ewc");
  CHECK(loaded.tasks() == 2);
  CHECK(loaded.value(theta) == penalty.value(theta));
  CHECK_THROWS_WITH_AS(EwcPenalty<double>(1.0).load(dir / "ewc"), doctest::Contains("lambda"), std::runtime_error);
  CHECK_THROWS_AS(penalty.add_task(VectorX<double>::Ones(3), VectorX<double>::Zero(3)), std::invalid_argument);
  CHECK_THROWS_AS(penalty.value(VectorX<double>::Zero(3)), std::invalid_argument);
}

TEST_CASE("EWC Fisher: the minibatch-mean score estimator gives about (1/B) E_s[1/sigma^2] on the mean head's bias") {
  // d log N(u; mu, sigma) / d b_mean = (u - mu) / sigma^2 with u ~ N(mu, sigma): the squared
  // minibatch mean over B states has expectation (1/B^2) sum_b 1/sigma_b^2.
  const ObservationSpec spec{3, {}};
  ActorCritic<double> model(spec, 2, tiny_model(), 4);
  const ReplayBuffer data = synthetic_buffer(3, 2, 30, 8, random_action);
  const int actor = model.store.require_group(groups::actor);
  const int batch = 4, minibatches = 20000;
  const VectorX<double> fisher = fisher_diagonal(model.encoder, model.policy, model.store, actor, {&data}, FisherConfig{minibatches, batch}, 5);
  Tape<double> t;
  const M states = data.states().leftCols(data.size()).cast<double>();
  const GaussianParams<double> p = model.policy.forward(t, model.store, model.encoder.forward(t, model.store, t.constant(states)));
  const M inv_var = (-2 * p.log_std.value().array()).exp().matrix();
  const ParamRef bias = tensor_ref(model.store, groups::actor, "policy.heads.bias");  // rows [0, A): the mean
  for (int d = 0; d < 2; ++d) {
    const double expected = inv_var.row(d).mean() / batch;
    INFO("action dim " << d);
    CHECK(fisher(bias.offset + d) == doctest::Approx(expected).epsilon(0.05));
  }
}

TEST_CASE("TD3+BC: target smoothing noise is clipped, the TD target and the actor loss equal their formulas") {
  // smoothing alone
  const M action = (M(2, 3) << 0.1, 0.9, -0.2, -0.95, 0.0, 0.3).finished();
  const M big = (M(2, 3) << 10, 10, -10, 10, -10, 1).finished();
  M out;
  smooth_target_action(action, big, 0.2, 0.5, out);
  const M expected = (M(2, 3) << 0.6, 1.0, -0.7, -0.45, -0.5, 0.5).finished();
  CHECK((out - expected).cwiseAbs().maxCoeff() < 1e-12);

  const ObservationSpec spec{3, {}};
  RlpdConfig cfg = tiny_rlpd();
  cfg.gamma = 0.9;
  Rlpd<double> learner(spec, 2, cfg, 7);
  Td3Bc<double> td3(learner, Td3BcConfig{}, 1);
  CHECK_THROWS_WITH_AS(Td3Bc<double>(learner, Td3BcConfig{}, 1), doctest::Contains("actor_target"), std::invalid_argument);
  ActorCritic<double>& m = learner.model();
  CHECK(m.store.values(m.store.require_group(groups::actor_target)) == m.store.values(m.store.require_group(groups::actor)));
  make_critic_constant(m, groups::critic_target, 0.5);
  const ReplayBuffer buf = synthetic_buffer(3, 2, 12, 3, random_action);
  Batch<double> b;
  b.resize(spec, 2, 12);
  for (int i = 0; i < 12; ++i) buf.copy_into(b, i, i);

  // Large noise (|sigma eps| >= 0.6): every target action sits at pi_target(s') +- 0.5, clipped to [-1, 1].
  M eps = random_matrix(2, 12, 9, 3, 50);
  for (Eigen::Index i = 0; i < eps.size(); i += 2) eps(i) = -eps(i);
  const M y = td3.td_target(b, eps);
  Tape<double> t;
  const M pi_next = td3.actor_target().mode(t, m.store, m.encoder.forward(t, m.store, t.constant(b.next_state))).value();
  const M& a_next = td3.last_target_action();
  for (Eigen::Index i = 0; i < a_next.size(); ++i) {
    const double shifted = pi_next(i) + (eps(i) > 0 ? 0.5 : -0.5);
    CHECK(a_next(i) == doctest::Approx(std::clamp(shifted, -1.0, 1.0)));
  }
  for (int i = 0; i < 12; ++i) CHECK(y(0, i) == doctest::Approx(b.reward(0, i) + 0.9 * b.not_terminated(0, i) * 0.5));

  // Constant critic Q = 0.7: lambda = alpha / 0.7 and the loss is -alpha + mean_b ||pi(s_b) - a_b||^2.
  make_critic_constant(m, groups::critic, 0.7);
  Tape<double> ta;
  const double loss = td3.actor_loss(ta, m.store, b).value()(0, 0);
  Tape<double> tp;
  const M pi = m.policy.mode(tp, m.store, m.encoder.forward(tp, m.store, tp.constant(b.state))).value();
  const double bc = (pi - b.action).colwise().squaredNorm().mean();
  CHECK(td3.last_lambda() == doctest::Approx(10.0 / 0.7));
  CHECK(loss == doctest::Approx(-10.0 + bc).epsilon(1e-12));

  // With a non-constant critic the composed actor loss still matches finite differences.
  Rlpd<double> learner2(spec, 2, tiny_rlpd(), 8);
  Td3Bc<double> td3b(learner2, Td3BcConfig{}, 2);
  const GradCheckResult r = check_param_gradient(learner2.model().store, tiny_rlpd().routing.mask(streams::actor, learner2.model().store),
                                                 [&](Tape<double>& tt, ParamStore<double>& s) { return td3b.actor_loss(tt, s, b, 3.0); });
  INFO(r.worst);
  CHECK(r.ok);
}

TEST_CASE("TD3+BC updates the actor and all targets every policy_delay-th critic update only") {
  const ObservationSpec spec{3, {}};
  Rlpd<double> learner(spec, 2, tiny_rlpd(), 9);
  Td3Bc<double> td3(learner, Td3BcConfig{}, 3);
  const ReplayBuffer buf = synthetic_buffer(3, 2, 32, 4, random_action);
  auto& s = learner.model().store;
  const int actor = s.require_group(groups::actor), actor_t = s.require_group(groups::actor_target);
  const int critic = s.require_group(groups::critic), critic_t = s.require_group(groups::critic_target);
  const VectorX<double> a0 = s.values(actor), at0 = s.values(actor_t), c0 = s.values(critic), ct0 = s.values(critic_t);
  const Td3BcStats first = td3.step(buf);
  CHECK_FALSE(first.actor_updated);
  CHECK(s.values(actor) == a0);
  CHECK(s.values(actor_t) == at0);
  CHECK(s.values(critic_t) == ct0);
  CHECK(s.values(critic) != c0);
  const Td3BcStats second = td3.step(buf);
  CHECK(second.actor_updated);
  CHECK(s.values(actor) != a0);
  CHECK(s.values(actor_t) != at0);
  CHECK(s.values(critic_t) != ct0);
}

TEST_CASE("sequential offline SAC and TD3+BC train on the current task's dataset only, continuing from the previous stage") {
  PointReachTasks family(2);
  std::vector<Archive> data;
  for (int k = 0; k < 2; ++k) data.push_back(Archive{"reach" + std::to_string(k), synthetic_buffer(6, 2, 64, 20 + k, random_action), 64});
  RlpdConfig rl = tiny_rlpd();
  const ObservationSpec spec = family.envs[0]->observation_spec();
  for (const OfflineRl algo : {OfflineRl::Sac, OfflineRl::Td3Bc}) {
    INFO((algo == OfflineRl::Sac ? "SAC" : "TD3+BC"));
    SequentialOfflineRlConfig cfg;
    cfg.algorithm = algo;
    cfg.rlpd = rl;
    cfg.steps = 20;
    cfg.run = quick_eval();
    SequentialOfflineRL<double> method(family.tasks(), data, cfg, 5, nullptr);
    const auto& results = method.run();
    REQUIRE(results.size() == 2);
    CHECK(results[1].gradient_steps == 20);
    CHECK(results[1].eval_sets.size() == 2);

    // The same learner driven by hand: stage k draws both batch halves from dataset k only.
    Rlpd<double> reference(spec, 2, rl, 5);
    std::unique_ptr<Td3Bc<double>> td3;
    if (algo == OfflineRl::Td3Bc) td3 = std::make_unique<Td3Bc<double>>(reference, Td3BcConfig{}, derive_seed(5, seed_streams::td3bc_noise, 0));
    for (int k = 0; k < 2; ++k) {
      const ReplayBuffer& d = data[std::size_t(k)].transitions;
      if (td3)
        for (int s = 0; s < 20; ++s) td3->step(d);
      else
        for (int s = 0; s < 10; ++s) reference.step(d, d);
    }
    const auto& got = method.learner().model().store;
    const auto& want = reference.model().store;
    for (int g = 0; g < got.num_groups(); ++g) {
      INFO("group " << got.group_at(g).name);
      CHECK(got.values(g) == want.values(g));
    }
  }
}

TEST_CASE("DisCoRL: the student matches each of two clearly different experts on that expert's states") {
  // Two experts with opposite mean-head biases; the tasks' states differ in their cue coordinates
  // (4, 5), as PointReach's do, so one student can tell them apart.
  PointReachTasks family(2);
  ActorCriticConfig arch = small_rlpd().model;
  const ObservationSpec spec = family.envs[0]->observation_spec();
  std::vector<PolicySnapshot<float>> experts;
  std::vector<Archive> data;
  for (int k = 0; k < 2; ++k) {
    ActorCritic<float> e(spec, 2, arch, 30 + k);
    const int g = e.store.require_group(groups::actor);
    for (const auto& t : e.store.group_at(g).tensors)
      if (t.name == "policy.heads.bias") e.store.value(ParamRef{g, t.offset, 2, 1}).setConstant(k == 0 ? 1.0f : -1.0f);  // the mean rows
    experts.push_back(snapshot_policy(e));
    data.push_back(Archive{"reach" + std::to_string(k), synthetic_buffer(6, 2, 400, 40 + k, random_action, false, k == 0 ? 0.3f : -0.3f), 400});
  }
  DisCoRlConfig cfg;
  cfg.model = arch;
  cfg.steps = 1500;
  cfg.batch = 128;
  cfg.run = quick_eval();
  test::TempDir dir("cider_discorl_policies");
  cfg.run.policy_dir = dir / "policies";
  DisCoRL<float> method(family.tasks(), data, experts, cfg, 6, nullptr);
  const auto& results = method.run();
  REQUIRE(results.size() == 2);
  const double kl0 = method.loss_to_expert(0), kl1 = method.loss_to_expert(1);
  // The experts disagree strongly on each other's states: the student cannot match both by accident.
  const auto& out0 = method.expert_outputs(0);
  const auto& out1 = method.expert_outputs(1);
  const double gap0 = (out0.mean.array() - 1).abs().mean(), gap1 = (out1.mean.array() + 1).abs().mean();
  MESSAGE("DisCoRL reverse KL to expert 0 on its states " << kl0 << ", to expert 1 " << kl1 << "; stage-1 KL to expert 0 "
                                                            << results[0].metrics.at("kl/reach0"));
  CHECK(gap0 < 0.8);  // expert 0's means sit near +1, expert 1's near -1
  CHECK(gap1 < 0.8);
  CHECK(results[1].metrics.at("kl/reach0") == doctest::Approx(kl0));
  CHECK(kl0 < 0.05);
  CHECK(kl1 < 0.05);
  CHECK(results[1].training_transitions == 800);

  // Each stage's student is saved: the last is the current policy, and the first, put back,
  // evaluates as it did after stage 0 (a fresh student each stage, so the two differ).
  const PolicySnapshot<float> first = load_policy_snapshot<float>(stage_snapshot_dir(cfg.run.policy_dir, 0));
  const PolicySnapshot<float> last = load_policy_snapshot<float>(stage_snapshot_dir(cfg.run.policy_dir, 1));
  CHECK(last.actor == snapshot_policy(method.policy()).actor);
  CHECK(last.encoder == snapshot_policy(method.policy()).encoder);
  CHECK(first.actor != last.actor);
  load_policy(method.policy(), first);
  CHECK(method.evaluate_task(0) == results[0].eval_sets[0]);

  std::vector<PolicySnapshot<float>> wrong = experts;
  wrong[1].actor.conservativeResize(10);
  CHECK_THROWS_WITH_AS(DisCoRL<float>(family.tasks(), data, wrong, cfg, 6, nullptr), doctest::Contains("expert 1"), std::invalid_argument);
  std::vector<Archive> misnamed;
  misnamed.push_back(Archive{"reach1", data[0].transitions, 400});
  misnamed.push_back(Archive{"reach0", data[1].transitions, 400});
  CHECK_THROWS_WITH_AS(DisCoRL<float>(family.tasks(), misnamed, experts, cfg, 6, nullptr), doctest::Contains("dataset 0 is of task"),
                       std::invalid_argument);
}

TEST_CASE("bad baseline configurations are refused with errors that say what is wrong") {
  CHECK_THROWS_WITH_AS(FisherConfig({0, 256}).validate(), doctest::Contains("minibatches"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(EwcPenalty<float>(-1.0), doctest::Contains("lambda"), std::invalid_argument);
  Td3BcConfig td3;
  td3.policy_delay = 0;
  CHECK_THROWS_WITH_AS(td3.validate(), doctest::Contains("policy_delay"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(offline_rl_from_string("cql"), doctest::Contains("td3bc, sac"), std::invalid_argument);

  PointReachTasks family(2);
  std::vector<Archive> data;
  for (int k = 0; k < 2; ++k) data.push_back(Archive{"reach" + std::to_string(k), synthetic_buffer(6, 2, 16, k, random_action), 16});
  SequentialOfflineRlConfig rl;
  rl.steps = 0;
  CHECK_THROWS_WITH_AS(SequentialOfflineRL<float>(family.tasks(), data, rl, 1, nullptr), doctest::Contains("steps"), std::invalid_argument);
  std::vector<Archive> one(data.begin(), data.begin() + 1);
  CHECK_THROWS_WITH_AS(SequentialBC<float>(family.tasks(), one, SequentialBcConfig{}, 1, nullptr), doctest::Contains("1 datasets for 2 tasks"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(DisCoRL<float>(family.tasks(), data, {}, DisCoRlConfig{}, 1, nullptr), doctest::Contains("0 experts for 2 tasks"),
                       std::invalid_argument);

  EwcConfig bad_ewc;
  bad_ewc.lambda = -1;
  CHECK_THROWS_WITH_AS(EwcRegulariser<float>{bad_ewc}, doctest::Contains("EwcConfig.lambda"), std::invalid_argument);
}

namespace {
// Finetune+EWC (methods::ewc) and its regulariser, to inspect the penalty.
std::pair<ContinualMethod<float>, const EwcRegulariser<float>*> ewc_method() {
  ContinualMethod<float> m = methods::ewc<float>();
  return {m, dynamic_cast<const EwcRegulariser<float>*>(m.regulariser.get())};
}

ContinualConfig small_continual() {
  ContinualConfig c;
  c.rlpd = small_rlpd();
  c.trainer.max_env_steps = 1500;
  c.trainer.eval_interval = 250;
  c.trainer.eval_episodes = 20;
  c.trainer.log_interval = 0;
  c.eval_sets = 2;
  c.eval_episodes = 20;
  return c;
}
template <class Results>
std::string matrix_string(const Results& stages) {
  std::ostringstream s;
  s.precision(2);
  for (std::size_t k = 0; k < stages.size(); ++k) {
    s << " stage" << k << "[";
    for (const auto& sets : stages[k].eval_sets) s << " " << mean_of(sets);
    s << " ]";
  }
  return s.str();
}
double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
}  // namespace

// Observed (seed 3, Release, 12 Dec 2026; S[i][k] as "stage k [task 0 .. k]", 2 sets x 20 episodes):
//   experts            [1] [0 1]   datasets of 841 and 1074 transitions
//   Finetune+EWC       [1] [0 1]   final penalty ~2e-7: at lambda = 1 / |theta| it barely acts
//   Sequential BC      [1] [0 0]   NLL -7.7 -> -12.9 on task 1's 264 interventions (2000 steps); the
//                                  operator's actions are almost all saturated at +-1, and task-1
//                                  success swings with the step count (1.0 at 1000 steps, 0 at 300/3000)
//   Sequential TD3+BC  [1] [0 1]
//   Sequential SAC     [1] [0 0]   at 2000 steps of batch 128 (task 1 reached 1.0 with 3000 of 256)
//   DisCoRL            [1] [1 1]   reverse KL to the experts ~0.007
// Only what the definitions guarantee is asserted here; the learning outcomes are printed.
TEST_CASE("every baseline runs end to end on two conflicting PointReach tasks") {
  test::TempDir dir("cider_baselines");
  PointReachTasks family(2);  // goals at 0 and 120 degrees (the 3-task family's first two)
  const std::uint64_t seed = 3;

  // Independent experts with unbounded archives: the datasets and teachers of the offline methods.
  auto clock = std::chrono::steady_clock::now();
  ContinualConfig ec = small_continual();
  ec.scratch_every_stage = true;
  ec.archive.capacity = 0;
  auto experts = std::make_shared<std::vector<PolicySnapshot<float>>>();
  ContinualLoop<float> expert_run(family.tasks(), methods::finetune<float>(), ec, seed, dir / "experts", nullptr);
  expert_run.set_hooks(expert_snapshot_hooks(experts));
  const auto& ex = expert_run.run();
  const std::vector<Archive>& datasets = expert_run.archives().archives();
  MESSAGE("experts" << matrix_string(ex) << " (" << seconds_since(clock) << " s; dataset sizes " << datasets[0].transitions.size()
                    << ", " << datasets[1].transitions.size() << ")");
  REQUIRE(experts->size() == 2);
  CHECK(load_policy_snapshot<float>(dir / "experts" / "experts" / "01").actor == (*experts)[1].actor);
  CHECK(datasets[1].transitions.size() == datasets[1].source_transitions);  // unbounded: every transition kept

  // Finetune+EWC, interrupted after stage 0 and resumed by a new run object with a fresh penalty:
  // the penalty of task 0 comes back from <run_dir>/ewc.
  clock = std::chrono::steady_clock::now();
  VectorX<float> anchor0;
  {
    const auto [method, regulariser] = ewc_method();
    const EwcPenalty<float>* first = &regulariser->penalty();
    ContinualLoop<float> ewc_run({family.tasks()[0]}, method, small_continual(), seed, dir / "ewc", nullptr);
    ewc_run.run();
    REQUIRE(first->tasks() == 1);
    anchor0 = first->anchor(0);
    CHECK(first->last_value() == 0.0);  // nothing to consolidate during the first task
  }
  const auto [method, regulariser] = ewc_method();
  const EwcPenalty<float>* penalty = &regulariser->penalty();
  ContinualLoop<float> ewc_run(family.tasks(), method, small_continual(), seed, dir / "ewc", nullptr);
  const auto& ewc = ewc_run.run();
  MESSAGE("finetune+ewc" << matrix_string(ewc) << " (" << seconds_since(clock) << " s; final penalty " << penalty->last_value() << ")");
  REQUIRE(penalty->tasks() == 2);
  CHECK(penalty->anchor(0) == anchor0);
  CHECK(penalty->last_value() > 0);  // stage 1's actor updates were penalised

  clock = std::chrono::steady_clock::now();
  SequentialBcConfig bc_cfg;
  bc_cfg.model = small_rlpd().model;
  bc_cfg.steps = 2000;
  bc_cfg.run.eval_sets = 2;
  SequentialBC<float> bc(family.tasks(), datasets, bc_cfg, seed, nullptr);
  const auto& bcr = bc.run();
  MESSAGE("sequential BC" << matrix_string(bcr) << " (" << seconds_since(clock) << " s; NLL " << bcr[1].loss_curve.front().second << " -> "
                          << bcr[1].last_loss << " on " << bcr[1].training_transitions << " interventions)");
  CHECK(bcr[1].gradient_steps == 2000);

  for (const OfflineRl algo : {OfflineRl::Td3Bc, OfflineRl::Sac}) {
    clock = std::chrono::steady_clock::now();
    SequentialOfflineRlConfig rl_cfg;
    rl_cfg.algorithm = algo;
    rl_cfg.rlpd = small_rlpd();
    rl_cfg.steps = 2000;
    rl_cfg.run.eval_sets = 2;
    SequentialOfflineRL<float> rl(family.tasks(), datasets, rl_cfg, seed, nullptr);
    const auto& r = rl.run();
    MESSAGE(std::string(algo == OfflineRl::Td3Bc ? "sequential TD3+BC" : "sequential offline SAC") << matrix_string(r) << " ("
                                                                                          << seconds_since(clock) << " s)");
    CHECK(r[1].gradient_steps == 2000);
  }

  clock = std::chrono::steady_clock::now();
  DisCoRlConfig dc;
  dc.model = small_rlpd().model;
  dc.steps = 3000;
  dc.run.eval_sets = 2;
  DisCoRL<float> disco(family.tasks(), datasets, *experts, dc, seed, nullptr);
  const auto& d = disco.run();
  MESSAGE("DisCoRL" << matrix_string(d) << " (" << seconds_since(clock) << " s; KL to experts " << d[1].metrics.at("kl/reach0") << ", "
                    << d[1].metrics.at("kl/reach1") << ")");
  for (const auto* r : {&bcr, &d}) {
    REQUIRE(r->size() == 2);
    CHECK((*r)[1].eval_sets.size() == 2);
    CHECK((*r)[1].eval_sets[0].size() == 2);
  }
}

TEST_CASE("an experts run's directory loads back as the offline baselines' data; a wrong one is refused, naming the file") {
  test::TempDir dir("cider_expert_run");
  PointReachTasks family(2);
  ContinualConfig ec = small_continual();
  ec.trainer.max_env_steps = 300;
  ec.trainer.eval_interval = 0;
  ec.eval_sets = 1;
  ec.eval_episodes = 2;
  ec.scratch_every_stage = true;
  ec.archive.capacity = 0;
  auto experts = std::make_shared<std::vector<PolicySnapshot<float>>>();
  ContinualLoop<float> run(family.tasks(), methods::finetune<float>(), ec, 4, dir / "run", nullptr);
  run.set_hooks(expert_snapshot_hooks(experts));
  run.run();

  const ExpertRunData<float> data = load_expert_run<float>(dir / "run", {"reach0", "reach1"}, true);
  REQUIRE(data.datasets.size() == 2);
  REQUIRE(data.experts.size() == 2);
  for (std::size_t k = 0; k < 2; ++k) {
    INFO("task " << k);
    const ReplayBuffer& got = data.datasets[k].transitions;
    const ReplayBuffer& want = run.archives()[k].transitions;
    CHECK(data.datasets[k].task == family.tasks()[k].name);
    CHECK(got.size() == want.size());
    CHECK(got.size() == data.datasets[k].source_transitions);
    CHECK(got.states().leftCols(got.size()) == want.states().leftCols(want.size()));
    CHECK(got.actions().leftCols(got.size()) == want.actions().leftCols(want.size()));
    CHECK(data.experts[k].actor == (*experts)[k].actor);
    CHECK(data.experts[k].encoder == (*experts)[k].encoder);
  }
  CHECK(load_expert_run<float>(dir / "run", {"reach0", "reach1"}, false).experts.empty());

  // Another task order or task count, a missing expert, a bounded archive.
  CHECK_THROWS_WITH_AS(load_expert_run<float>(dir / "run", {"reach1", "reach0"}, false),
                       doctest::Contains("archives/00-reach1/manifest.json not found"), std::runtime_error);
  CHECK_THROWS_WITH_AS(load_expert_run<float>(dir / "run", {"reach0"}, false), doctest::Contains("datasets of 2 tasks, this sequence has 1"),
                       std::runtime_error);
  std::filesystem::remove_all(expert_snapshot_dir(dir / "run", 1));
  CHECK_THROWS_WITH_AS(load_expert_run<float>(dir / "run", {"reach0", "reach1"}, true),
                       doctest::Contains("experts/01/manifest.json not found: no expert policy of task 1 'reach1'"), std::runtime_error);
  Archive bounded = run.archives()[0];
  bounded.source_transitions += 1;
  save_archive(bounded, dir / "bounded" / "archives" / ArchiveStore::directory_name(0, "reach0"));
  CHECK_THROWS_WITH_AS(load_expert_run<float>(dir / "bounded", {"reach0"}, false), doctest::Contains("a bounded archive"), std::runtime_error);
}

TEST_CASE("online and offline stage results make reports of one form: S, wall time and evaluation episodes alike") {
  const std::vector<std::string> names{"a", "b"};
  StageResult online;
  online.eval_sets = {{0.5, 1.0}};
  online.training.curve = {{0, 0.0}, {1003, 1.0}};
  online.training.env_steps = 1003;
  online.training.interventions = 7;
  online.training.eval_episodes = 40;
  online.wall_seconds = 2.5;
  const RunReport on = make_run_report("cider", json::object(), 1, names, {online}, 2, 10, 1000.0);
  REQUIRE(on.stages.size() == 1);
  CHECK(on.success.sets(0, 0) == std::vector<double>{0.5, 1.0});
  CHECK(on.stages[0].curve.steps == std::vector<double>{0, 1003});
  CHECK(on.stages[0].step_budget == 1003);  // the stage ran past its budget to the episode end
  CHECK(on.stages[0].env_steps == 1003);
  CHECK(on.stages[0].interventions == 7);
  CHECK(on.stages[0].eval_episodes == 40 + 1 * 2 * 10);
  CHECK(on.stages[0].wall_time_s == 2.5);
  CHECK(on.stages[0].handed_over_at == -1);
  online.training.best_at = 0;
  online.training.restored_best = true;  // the stage handed over its first evaluation's parameters
  CHECK(make_run_report("cider", json::object(), 1, names, {online}, 2, 10, 1000.0).stages[0].handed_over_at == 0);

  std::vector<OfflineStageResult> offline(2);
  offline[0].task = "a";
  offline[0].eval_sets = {{1.0, 0.0}};
  offline[0].wall_seconds = 1.0;
  offline[0].gradient_steps = 600;
  offline[0].loss_curve = {{300, 0.5}, {600, 0.25}};
  offline[1].task = "b";
  offline[1].eval_sets = {{0.0, 0.0}, {1.0, 1.0}};
  offline[1].wall_seconds = 3.0;
  offline[1].metrics["kl/a"] = 0.1;
  const RunReport off = make_run_report("bc", json{{"data", "runs/experts"}}, 2, names, offline, 2, 10);
  const RunReport back = run_report_from_json(to_json(off));
  REQUIRE(back.stages.size() == 2);
  CHECK(back.success.completed_stages() == 2);
  CHECK(back.success.sets(0, 1) == std::vector<double>{0.0, 0.0});
  CHECK(back.success.sets(1, 1) == std::vector<double>{1.0, 1.0});
  CHECK_FALSE(back.success.has(1, 0));
  CHECK(back.stages[1].eval_episodes == 2 * 2 * 10);
  CHECK(back.stages[1].env_steps == 0);
  CHECK(back.stages[1].curve.steps.empty());
  CHECK(back.stages[1].wall_time_s == 3.0);
  CHECK(back.config.at("data") == "runs/experts");
  const json details = offline_stages_json(offline);
  CHECK(details.at("stages").size() == 2);
  CHECK(details.at("stages")[0].at("loss_curve").at("loss") == json({0.5, 0.25}));
  CHECK(details.at("stages")[1].at("metrics").at("kl/a") == 0.1);
}
