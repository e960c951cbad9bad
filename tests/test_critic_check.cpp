#include <doctest/doctest.h>

#include "cider/algo/critic_check.hpp"

using namespace cider;

namespace {
ObservationSpec spec() { return ObservationSpec{3, {CameraSpec{"wrist", 1, 2, 2}}}; }

Observation obs(float v) {
  Observation o;
  o.state = Vector::Constant(3, v);
  o.images = {std::vector<std::uint8_t>(4, std::uint8_t(10 * v))};
  return o;
}

struct Step {
  double reward;
  bool terminated, truncated;
};

ReplayBuffer buffer_of(const std::vector<Step>& steps, Eigen::Index capacity = 0) {
  ReplayBuffer b(spec(), 2, capacity > 0 ? capacity : Eigen::Index(steps.size()));
  for (std::size_t i = 0; i < steps.size(); ++i) {
    Vector a(2);
    a << 0.3f - 0.1f * float(i % 5), 0.2f;
    b.add(obs(0.1f * float(i)), a, steps[i].reward, obs(0.1f * float(i + 1)), steps[i].terminated, steps[i].truncated, false);
  }
  return b;
}

// The encoder's features of stored state i alone, on tape t.
Var<float> features(Tape<float>& t, const ActorCritic<float>& m, const ReplayBuffer& b, Eigen::Index i) {
  Matrix<float> s(3, 1), img(4, 1);
  std::vector<Matrix<float>> imgs{img};
  b.copy_observation_into(s, imgs, 0, i);
  return m.encoder.forward(t, m.store, t.constant(s), {t.constant(imgs[0])});
}

// The policy's deterministic action in stored state i.
Matrix<float> mode(const ActorCritic<float>& m, const ReplayBuffer& b, Eigen::Index i) {
  Tape<float> t;
  return m.policy.mode(t, m.store, features(t, m, b, i)).value();
}

// min over the critics of Q(s_i, action) for stored state i
double min_q(const ActorCritic<float>& m, const ReplayBuffer& b, Eigen::Index i, const Matrix<float>& action) {
  Tape<float> t;
  return double(colwise_min(m.critic.forward(t, m.store, features(t, m, b, i), t.constant(action))).value()(0, 0));
}
}  // namespace

TEST_CASE("discounted returns restart at every episode end and stop at the buffer's end") {
  // a success after three steps, a truncated two-step episode, then an unfinished one
  const ReplayBuffer b = buffer_of({{0, false, false}, {0, false, false}, {1, true, false}, {0, false, false},
                                    {0, false, true}, {0, false, false}, {1, false, false}});
  const Eigen::VectorXd g = discounted_returns(b, 0.5);
  REQUIRE(g.size() == 7);
  const double expected[] = {0.25, 0.5, 1, 0, 0, 0.5, 1};
  for (int i = 0; i < 7; ++i) CHECK(g(i) == doctest::Approx(expected[i]));
  CHECK(discounted_returns(b, 1.0)(0) == doctest::Approx(1));
  CHECK_THROWS_WITH_AS(discounted_returns(b, 1.5), doctest::Contains("gamma"), std::invalid_argument);
  // a ring buffer that has overwritten its oldest transitions no longer holds whole episodes in order
  const ReplayBuffer wrapped = buffer_of({{0, false, false}, {1, true, false}, {0, false, false}}, 2);
  CHECK_THROWS_WITH_AS(discounted_returns(wrapped, 0.9), doctest::Contains("wrapped"), std::invalid_argument);
}

TEST_CASE("critic check: means of min-Q over the stored and the policy's actions, equal when the data is the policy's") {
  const ActorCritic<float> model(spec(), 2, ActorCriticConfig{}, 4);
  std::vector<Step> steps(11, Step{0, false, false});
  const ReplayBuffer b = buffer_of(steps);

  const CriticCheck c = check_critic(model, b, 4);  // chunks of 4: the last is short
  double q_stored = 0, q_policy = 0, distance = 0;
  int preferred = 0;
  for (Eigen::Index i = 0; i < b.size(); ++i) {
    const Matrix<float> mine = mode(model, b, i), stored = b.actions().col(i);
    const double qs = min_q(model, b, i, stored), qp = min_q(model, b, i, mine);
    q_stored += qs;
    q_policy += qp;
    preferred += qp > qs;
    distance += double((mine - stored).norm());
  }
  CHECK(c.q_stored == doctest::Approx(q_stored / 11).epsilon(1e-5));
  CHECK(c.q_policy == doctest::Approx(q_policy / 11).epsilon(1e-5));
  CHECK(c.policy_preferred == doctest::Approx(preferred / 11.0));
  CHECK(c.action_distance == doctest::Approx(distance / 11).epsilon(1e-5));
  CHECK(c.action_distance > 0.01);

  // data whose actions are the policy's own: the two ratings agree and the actions coincide
  ReplayBuffer own(spec(), 2, 11);
  for (Eigen::Index i = 0; i < b.size(); ++i)
    own.add(obs(0.1f * float(i)), mode(model, b, i).col(0), 0, obs(0.1f * float(i + 1)), false, false, false);
  const CriticCheck same = check_critic(model, own);
  CHECK(same.q_policy == doctest::Approx(same.q_stored).epsilon(1e-5));
  CHECK(same.action_distance < 1e-5);

  const ActorCritic<float> other(ObservationSpec{5, {}}, 2, ActorCriticConfig{}, 4);
  CHECK_THROWS_WITH_AS(check_critic(other, b), doctest::Contains("do not fit"), std::invalid_argument);
}
