// The actor's act() makes no heap allocation after warm-up, also right after parameter updates
// have been applied, and record() allocates nothing until a chunk is sent. Eigen's allocations
// are trapped with EIGEN_RUNTIME_NO_MALLOC; others by counting operator new in this thread (the
// ZeroMQ I/O threads allocate on their own).
#include <stdexcept>
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) \
  if (!(x)) throw std::runtime_error("Eigen assertion: " #x)

#include <doctest/doctest.h>

#include "cider/env/point_reach.hpp"
#include "cider/fleet/actor.hpp"
#include "cider/fleet/learner.hpp"

#include <cstdlib>
#include <new>

namespace {
thread_local long t_allocations = 0;
}
// GCC pairs inlined std::allocator calls with these replacements and warns of a mismatch that is
// not there (both sides use malloc/free).
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  ++t_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

using namespace cider;
using namespace cider::fleet;

namespace {
template <class Body>
long allocations_during(Body&& body) {
  const long before = t_allocations;
  Eigen::internal::set_is_malloc_allowed(false);
  try {
    body();
  } catch (...) {
    Eigen::internal::set_is_malloc_allowed(true);
    throw;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  return t_allocations - before;
}
}  // namespace

TEST_CASE("act() allocates nothing after warm-up, across parameter updates, and record() only when it sends") {
  PointReach env(point_reach_task(1, 3));
  RlpdConfig rc;
  rc.model.trunk_features = 32;
  rc.model.actor_trunk.hidden = {32, 32};
  rc.model.critic_mlp.hidden = {32, 32};
  rc.batch_size = 16;
  Rlpd<float> learner(env.observation_spec(), env.action_dim(), rc, 3);
  LearnerConfig lc;
  lc.endpoint = "tcp://127.0.0.1:*";
  lc.publish_every = 1;
  FleetLearner<float> fleet(lc, learner);
  ActorConfig ac;
  ac.endpoint = fleet.endpoint();
  ac.chunk = 10;
  FleetActor<float> actor(ac, env.observation_spec(), env.action_dim(), rc.model, 3);
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (!actor.connected() && std::chrono::steady_clock::now() < until) {
    fleet.poll(1);
    actor.poll();
  }
  REQUIRE(actor.connected());

  const Observation obs = env.reset(1);
  actor.act(obs, false);
  actor.act(obs, true);
  Observation next = obs;
  StepResult step;
  step.observation = next;
  step.action = Vector::Zero(2);
  for (int round = 0; round < 5; ++round) {
    // a new version arrives (this part may allocate: receiving and decoding)
    for (Eigen::Index i = 0; i < learner.model().store.values(0).size(); ++i) learner.model().store.values(0)(i) += 0.01f;
    fleet.publish();
    const std::uint64_t want = fleet.stats().version;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (actor.param_version() != want && std::chrono::steady_clock::now() < deadline) {
      fleet.poll(1);
      actor.poll();
    }
    REQUIRE(actor.param_version() == want);
    CHECK(allocations_during([&] {
            for (int i = 0; i < 20; ++i) {
              actor.act(obs, false);
              actor.act(obs, true);
            }
          }) == 0);
    // nine records stay in the preallocated chunk; the tenth sends
    CHECK(allocations_during([&] {
            for (int i = 0; i < 9; ++i) actor.record(obs, step);
          }) == 0);
    actor.record(obs, step);
  }
}
