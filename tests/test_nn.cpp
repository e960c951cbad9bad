#include <doctest/doctest.h>

#include "cider/autodiff/grad_check.hpp"
#include "cider/nn/critic.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"
#include "cider/nn/policy_runner.hpp"
#include "cider/optim/polyak.hpp"

#include "test_util.hpp"

using namespace cider;
using M = Matrix<double>;

namespace {
using test::random_matrix;
}  // namespace

TEST_CASE("Linear computes W x + b and initialises inside +-1/sqrt(in)") {
  ParamStore<double> store;
  std::mt19937_64 rng(1);
  Linear<double> lin(store, "g", "fc", 16, 4, rng);
  const double bound = 1.0 / 4.0;
  CHECK(store.value(lin.weight()).cwiseAbs().maxCoeff() <= bound);
  CHECK(store.value(lin.weight()).cwiseAbs().maxCoeff() > 0.5 * bound);
  CHECK(store.value(lin.bias()).cwiseAbs().maxCoeff() <= bound);
  Tape<double> t;
  const M x = random_matrix(16, 3, 2);
  const M y = lin.forward(t, store, t.constant(x)).value();
  const M expected = (store.value(lin.weight()) * x).colwise() + store.value(lin.bias()).col(0);
  CHECK(y.isApprox(expected));
}

TEST_CASE("MLP of the paper's actor size has the expected parameter count, in one contiguous group") {
  ParamStore<float> store;
  std::mt19937_64 rng(2);
  Mlp<float> mlp(store, "actor", "trunk", 64, MlpConfig{{256, 256}, true, Activation::Tanh, 0}, rng);
  const Eigen::Index expected = (64 * 256 + 256) + 2 * 256 + (256 * 256 + 256) + 2 * 256;
  CHECK(store.values(store.require_group("actor")).size() == expected);
  CHECK(store.num_groups() == 1);
  CHECK(mlp.out_features() == 256);
}

TEST_CASE("MLP on two inputs equals the MLP on their concatenation, value and gradients") {
  const MlpConfig configs[] = {{{5, 4}, true, Activation::Tanh, 1},
                               {{5}, false, Activation::Relu, 2},
                               {{5}, true, Activation::Identity, 0},
                               {{}, true, Activation::Tanh, 3}};
  const M x1 = random_matrix(3, 4, 60), x2 = random_matrix(2, 4, 61);
  M x12(5, 4);
  x12 << x1, x2;
  for (const MlpConfig& config : configs) {
    ParamStore<double> store;
    std::mt19937_64 rng(4);
    Mlp<double> mlp(store, "g", "m", 5, config, rng);
    store.zero_grad(0);
    Tape<double> t;
    t.reset(GroupMask::all());
    const Var<double> a = t.variable(x1), b = t.variable(x2);
    const Var<double> y = mlp.forward(t, store, a, b);
    const M seed = random_matrix(y.rows(), y.cols(), 62);
    t.backward(y, seed);
    const M y_split = y.value(), da = t.grad(a), db = t.grad(b), dw_split = store.grads(0);
    store.zero_grad(0);
    t.reset(GroupMask::all());
    const Var<double> ab = t.variable(x12);
    const Var<double> y_cat = mlp.forward(t, store, ab);
    t.backward(y_cat, seed);
    INFO("hidden layers " << config.hidden.size() << ", out " << config.out);
    CHECK((y_split - y_cat.value()).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((da - t.grad(ab).topRows(3)).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((db - t.grad(ab).bottomRows(2)).cwiseAbs().maxCoeff() < 1e-12);
    CHECK((dw_split - store.grads(0)).cwiseAbs().maxCoeff() < 1e-12);
  }
}

TEST_CASE("encoder, policy and critic compose; parameter gradients match finite differences") {
  ParamStore<double> store;
  std::mt19937_64 rng(3);
  EncoderConfig ec;
  ec.state_dim = 3;
  ec.cameras = {CameraSpec{"wrist", 2, 3, 3}};
  ec.state_features = 4;
  ec.image_features = 5;
  ec.num_masks = 2;
  Encoder<double> enc(store, "encoder", ec, rng);
  CHECK(enc.out_features() == 9);
  PolicyConfig pc;
  pc.trunk.hidden = {6, 5};
  pc.action_dim = 2;
  GaussianPolicy<double> pol(store, "actor", enc.out_features(), pc, rng);
  CriticConfig cc;
  cc.mlp.hidden = {7, 4};
  CriticEnsemble<double> critic(store, "critic", enc.out_features(), 2, cc, rng);

  const M state = random_matrix(3, 4, 4), image = random_matrix(18, 4, 5, 0, 1), eps = random_matrix(2, 4, 6, -2, 2);
  auto loss = [&](Tape<double>& t, ParamStore<double>& s) {
    const Var<double> z = enc.forward(t, s, t.constant(state), {t.constant(image)});
    const SquashedSample<double> a = pol.sample(t, s, z, t.constant(eps));
    const Var<double> q = critic.forward(t, s, z, a.action);
    return mean(colwise_min(q)) + mean(a.log_prob);
  };
  const GradCheckResult r = check_param_gradient(store, GroupMask::all(), loss, {}, 200);
  INFO(r.worst);
  CHECK(r.ok);
}

TEST_CASE("policy: clamped log-std, deterministic mode is tanh(mean)") {
  ParamStore<double> store;
  std::mt19937_64 rng(7);
  PolicyConfig pc;
  pc.trunk.hidden = {8};
  pc.action_dim = 3;
  pc.log_std_min = -0.01;
  pc.log_std_max = 0.01;
  GaussianPolicy<double> pol(store, "actor", 5, pc, rng);
  Tape<double> t;
  const Var<double> x = t.constant(random_matrix(5, 10, 8, -3, 3));
  const GaussianParams<double> p = pol.forward(t, store, x);
  CHECK(p.log_std.value().maxCoeff() <= 0.01);
  CHECK(p.log_std.value().minCoeff() >= -0.01);
  const M mode = pol.mode(t, store, x).value();
  CHECK(mode.isApprox(M(p.mean.value().array().tanh())));
  CHECK_THROWS_AS(GaussianPolicy<double>(store, "actor2", 5, PolicyConfig{{{8}, true, Activation::Tanh, 0}, 0}, rng),
                  std::invalid_argument);
}

TEST_CASE("critic ensemble members have separate parameters and outputs") {
  ParamStore<float> store;
  std::mt19937_64 rng(9);
  CriticEnsemble<float> critic(store, "critic", 10, 6, CriticConfig{}, rng);
  Tape<float> t;
  const Matrix<float> z = Matrix<float>::Random(10, 5), a = Matrix<float>::Random(6, 5);
  const Matrix<float> q = critic.forward(t, store, t.constant(z), t.constant(a)).value();
  CHECK(q.rows() == 2);
  CHECK(q.cols() == 5);
  CHECK((q.row(0) - q.row(1)).cwiseAbs().maxCoeff() > 1e-4f);
  const auto& tensors = store.group_at(0).tensors;
  CHECK(tensors.front().name.rfind("q0.", 0) == 0);
  CHECK(tensors.back().name.rfind("q1.", 0) == 0);
}

TEST_CASE("target networks are groups: copy and Polyak average are vector ops") {
  ParamStore<float> store;
  std::mt19937_64 rng(10);
  CriticEnsemble<float> online(store, "critic", 4, 2, CriticConfig{}, rng);
  CriticEnsemble<float> target(store, "critic_target", 4, 2, CriticConfig{}, rng);
  const int on = store.require_group("critic"), tg = store.require_group("critic_target");
  CHECK((store.values(on) - store.values(tg)).norm() > 0);
  store.copy_values(on, tg);
  CHECK(store.values(on) == store.values(tg));
  const VectorX<float> before = store.values(tg);
  store.values(on).array() += 1.0f;
  polyak_update(store, on, tg, 0.005);
  CHECK((store.values(tg) - (before.array() + 0.005f).matrix()).cwiseAbs().maxCoeff() < 1e-5f);
  ParamStore<float> other;
  Linear<float> l1(other, "a", "x", 3, 3, rng);
  Linear<float> l2(other, "b", "x", 3, 4, rng);
  CHECK_THROWS_AS(other.copy_values(0, 1), std::invalid_argument);
}

TEST_CASE("PolicyRunner acts at batch 1: deterministic equals the batched mode, stochastic varies") {
  ParamStore<float> store;
  std::mt19937_64 rng(11);
  EncoderConfig ec;
  ec.state_dim = 7;
  Encoder<float> enc(store, "encoder", ec, rng);
  GaussianPolicy<float> pol(store, "actor", enc.out_features(), PolicyConfig{}, rng);
  PolicyRunner<float> runner(enc, pol, store, 12);
  Observation obs;
  obs.state = Vector::Random(7);
  const VectorX<float> a1 = runner.act(obs, true);
  const VectorX<float> a2 = runner.act(obs, true);
  CHECK(a1 == a2);
  Tape<float> t;
  const Matrix<float> batched = pol.mode(t, store, enc.forward(t, store, t.constant(Matrix<float>(obs.state)))).value();
  CHECK((batched.col(0) - a1).cwiseAbs().maxCoeff() < 1e-6f);
  const VectorX<float> s1 = runner.act(obs, false);
  const VectorX<float> s2 = runner.act(obs, false);
  CHECK((s1 - s2).norm() > 1e-4f);
  CHECK(s1.cwiseAbs().maxCoeff() < 1.0f);
  obs.state = Vector::Random(5);
  CHECK_THROWS_AS(runner.act(obs, true), std::invalid_argument);
}

TEST_CASE("an encoder of width 0 passes the state through and still owns its (empty) group") {
  ParamStore<float> store;
  std::mt19937_64 rng(13);
  EncoderConfig ec;
  ec.state_dim = 5;
  ec.trunk_features = 0;
  Encoder<float> enc(store, "encoder", ec, rng);
  CHECK(enc.out_features() == 5);
  CHECK(store.find_group("encoder") >= 0);
  CHECK(store.values(store.require_group("encoder")).size() == 0);
  Tape<float> t;
  const Matrix<float> x = Matrix<float>::Random(5, 3);
  CHECK(enc.forward(t, store, t.constant(x)).value() == x);
}
