// After warm-up, a fixed-shape update and a batch-1 act() make no heap allocation: Eigen's own
// allocations are trapped with EIGEN_RUNTIME_NO_MALLOC, everything else by counting operator new.
#include "alloc_counter.hpp"

#include <doctest/doctest.h>

#include "cider/losses/distill.hpp"
#include "cider/nn/critic.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/policy_runner.hpp"
#include "cider/optim/adam.hpp"
#include "cider/routing/gradient_router.hpp"

using namespace cider;
using Mf = Matrix<float>;

namespace {

struct Agent {
  ParamStore<float> store;
  std::mt19937_64 rng{1};
  Encoder<float> encoder;
  GaussianPolicy<float> policy;
  CriticEnsemble<float> critic;
  explicit Agent(const EncoderConfig& ec) {
    encoder = Encoder<float>(store, groups::encoder, ec, rng);
    policy = GaussianPolicy<float>(store, groups::actor, encoder.out_features(), PolicyConfig{}, rng);
    critic = CriticEnsemble<float>(store, groups::critic, encoder.out_features(), 6, CriticConfig{}, rng);
  }
};
}  // namespace

TEST_CASE("a distillation update allocates nothing after warm-up") {
  EncoderConfig ec;
  ec.state_dim = 64;
  Agent agent(ec);
  const GradientRouter router = GradientRouter::preset("default");
  const GroupMask mask = router.mask(streams::distill, agent.store);
  Adam<float> adam(agent.store, mask);
  Tape<float> tape;
  const Mf states = Mf::Random(64, 256), teacher_mu = Mf::Random(6, 256), teacher_ls = Mf::Constant(6, 256, -1.f);
  float loss = 0;
  auto update = [&] {
    tape.reset(mask);
    const Var<float> z = agent.encoder.forward(tape, agent.store, tape.view(states.data(), 64, 256));
    const GaussianParams<float> s = agent.policy.forward(tape, agent.store, z);
    const Var<float> l = distill_loss(DistillLoss::ReverseKL, s, tape.view(teacher_mu.data(), 6, 256),
                                      tape.view(teacher_ls.data(), 6, 256));
    tape.backward(l);
    adam.step(agent.store);
    loss = l.value()(0, 0);
  };
  update();
  update();
  const float first = loss;
  CHECK(allocations_during([&] {
          for (int i = 0; i < 3; ++i) update();
        }) == 0);
  CHECK(loss < first);  // the updates really ran
}

TEST_CASE("a critic and actor update with images allocates nothing after warm-up") {
  EncoderConfig ec;
  ec.state_dim = 16;
  ec.cameras = {CameraSpec{"wrist", 1, 16, 16}};
  Agent agent(ec);
  Tape<float> tape, actor_tape;  // one tape per stream: each keeps the node shapes of its own graph
  const Mf states = Mf::Random(16, 32), images = Mf::Random(256, 32).cwiseAbs(), actions = Mf::Random(6, 32) * 0.5f,
           targets = Mf::Random(1, 32), eps = Mf::Random(6, 32);
  const GroupMask critic_mask = agent.store.mask_of({groups::encoder, groups::critic});
  const GroupMask actor_mask = agent.store.mask_of({groups::actor});
  Adam<float> critic_adam(agent.store, critic_mask), actor_adam(agent.store, actor_mask);
  std::vector<Var<float>> image_vars(1);
  auto update = [&] {
    tape.reset(critic_mask);
    image_vars[0] = tape.view(images.data(), 256, 32);
    Var<float> z = agent.encoder.forward(tape, agent.store, tape.view(states.data(), 16, 32), image_vars);
    const Var<float> q = agent.critic.forward(tape, agent.store, z, tape.view(actions.data(), 6, 32));
    tape.backward(mean(square(q - broadcast(tape.view(targets.data(), 1, 32), 2, 32))));
    critic_adam.step(agent.store);

    actor_tape.reset(actor_mask);
    image_vars[0] = actor_tape.view(images.data(), 256, 32);
    z = agent.encoder.forward(actor_tape, agent.store, actor_tape.view(states.data(), 16, 32), image_vars);
    const SquashedSample<float> a = agent.policy.sample(actor_tape, agent.store, z, actor_tape.view(eps.data(), 6, 32));
    const Var<float> qa = colwise_min(agent.critic.forward(actor_tape, agent.store, z, a.action));
    actor_tape.backward(mean(scale(a.log_prob, 0.01f) - qa));
    actor_adam.step(agent.store);
  };
  update();
  update();
  CHECK(allocations_during([&] { update(); }) == 0);
}

TEST_CASE("batch-1 act() allocates nothing after warm-up, deterministic or stochastic") {
  EncoderConfig ec;
  ec.state_dim = 64;
  Agent agent(ec);
  PolicyRunner<float> runner(agent.encoder, agent.policy, agent.store, 3);
  Observation obs;
  obs.state = Vector::Random(64);
  runner.act(obs, true);
  runner.act(obs, false);
  float sum = 0;
  CHECK(allocations_during([&] {
          for (int i = 0; i < 5; ++i) sum += runner.act(obs, i % 2 == 0).sum();
        }) == 0);
  CHECK(std::isfinite(sum));
}

TEST_CASE("the allocation trap itself fires") {
  static int* volatile sink = nullptr;
  CHECK(allocations_during([] { sink = new int(3); }) == 1);
  delete sink;
  CHECK_THROWS_AS(allocations_during([] {
                    Mf m(100, 100);
                    m.setZero();
                  }),
                  std::runtime_error);
}
