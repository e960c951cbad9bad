// The learner on several threads: ThreadPool runs every part once, GEMMs and layer norms split
// across threads give the bits one thread gives, and an RLPD learner or a distillation update with
// 2 or 3 threads makes the same parameters as with 1, step after step.
#include <doctest/doctest.h>

#include "cider/algo/rlpd.hpp"
#include "cider/autodiff/fused.hpp"
#include "cider/core/thread_pool.hpp"
#include "cider/losses/distill.hpp"

#include <atomic>
#include <cstring>
#include <random>
#include <set>
#include <thread>
#include <vector>

using namespace cider;

namespace {

using Mf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;

bool same_bits(const float* x, const float* y, Eigen::Index n) { return std::memcmp(x, y, std::size_t(n) * sizeof(float)) == 0; }
bool same_bits(const Mf& x, const Mf& y) { return x.rows() == y.rows() && x.cols() == y.cols() && same_bits(x.data(), y.data(), x.size()); }

template <class Store>
bool same_params(const Store& a, const Store& b) {
  if (a.num_groups() != b.num_groups()) return false;
  for (int g = 0; g < a.num_groups(); ++g)
    if (a.values(g).size() != b.values(g).size() || !same_bits(a.values(g).data(), b.values(g).data(), a.values(g).size())) return false;
  return true;
}

void fill(ReplayBuffer& buf, int n, int obs, int act, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  Observation o, next;
  o.state.resize(obs);
  next.state.resize(obs);
  Vector a(act);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < obs; ++d) o.state(d) = u(rng), next.state(d) = u(rng);
    for (int d = 0; d < act; ++d) a(d) = 0.9f * u(rng);
    buf.add(o, a, i % 10 == 0 ? 1.0 : 0.0, next, i % 10 == 0, false, false);
  }
}

}  // namespace

TEST_CASE("ThreadPool runs every part once, part p on its own thread, job after job") {
  ThreadPool pool(3);
  CHECK(pool.threads() == 3);
  for (int parts = 1; parts <= 3; ++parts) {
    std::vector<std::thread::id> ran(static_cast<std::size_t>(parts));
    std::atomic<int> calls{0};
    pool.run(parts, [&](int p) {
      ran[std::size_t(p)] = std::this_thread::get_id();
      calls.fetch_add(1);
    });
    CHECK(calls.load() == parts);
    CHECK(ran[0] == std::this_thread::get_id());
    CHECK(std::set<std::thread::id>(ran.begin(), ran.end()).size() == std::size_t(parts));
  }
  // Many short jobs in a row, the workers sometimes asleep between them: no part lost or repeated.
  long long sum = 0;
  std::vector<long long> part_sums(3, 0);
  for (int job = 0; job < 20000; ++job) {
    pool.run(job % 3 + 1, [&](int p) { part_sums[std::size_t(p)] += job; });
    if (job % 5000 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    sum += job;
  }
  long long expected0 = 0, expected1 = 0, expected2 = 0;
  for (int job = 0; job < 20000; ++job) {
    expected0 += job;
    if (job % 3 >= 1) expected1 += job;
    if (job % 3 == 2) expected2 += job;
  }
  CHECK(part_sums[0] == expected0);
  CHECK(part_sums[1] == expected1);
  CHECK(part_sums[2] == expected2);
  CHECK(sum == expected0);
}

TEST_CASE("ThreadPool refuses part counts it cannot run and a negative size") {
  ThreadPool pool(2);
  CHECK_THROWS_AS(pool.run(0, [](int) {}), std::invalid_argument);
  CHECK_THROWS_AS(pool.run(3, [](int) {}), std::invalid_argument);
  CHECK_THROWS_AS(ThreadPool(-1), std::invalid_argument);
  CHECK(ThreadPool(0).threads() >= 1);
  ThreadPool single(1);
  int called = 0;
  single.run(1, [&](int p) { called += p + 1; });
  CHECK(called == 1);
}

TEST_CASE("part_range covers a count with aligned, ordered pieces") {
  for (const long long count : {0LL, 1LL, 7LL, 12LL, 100LL, 256LL, 1001LL})
    for (int parts = 1; parts <= 4; ++parts)
      for (const long long align : {1LL, 12LL, 32LL}) {
        long long next = 0;
        for (int p = 0; p < parts; ++p) {
          const PartRange r = part_range(count, parts, p, align);
          CHECK(r.begin == next);
          CHECK(r.end >= r.begin);
          if (p + 1 < parts) CHECK(r.end % align == 0);
          next = r.end;
        }
        CHECK(next == count);
      }
}

TEST_CASE("Gemm<float> split across threads gives the bits of one thread") {
  ThreadPool pool2(2), pool3(3);
  Gemm<float> one, two, three;
  two.set_pool(&pool2);
  three.set_pool(&pool3);
  int split = 0;
  using Map = Gemm<float>::Map;
  using ConstMap = Gemm<float>::ConstMap;
  for (const auto& [m, n, k] : std::vector<std::array<Eigen::Index, 3>>{
           {256, 256, 256}, {256, 128, 262}, {12, 256, 256}, {256, 6, 256}, {6, 256, 256}, {64, 256, 64}, {70, 99, 300}, {33, 1000, 5}})
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb)
        for (const bool accumulate : {false, true}) {
          INFO("m=" << m << " n=" << n << " k=" << k << " ta=" << ta << " tb=" << tb << " accumulate=" << accumulate);
          const Mf a = ta ? Mf::Random(k, m) : Mf::Random(m, k), b = tb ? Mf::Random(n, k) : Mf::Random(k, n);
          const Mf c0 = Mf::Random(m, n);
          Mf c1 = c0, c2 = c0, c3 = c0;
          const ConstMap am(a.data(), a.rows(), a.cols()), bm(b.data(), b.rows(), b.cols());
          one.run(Map(c1.data(), m, n), am, ta, bm, tb, accumulate);
          two.run(Map(c2.data(), m, n), am, ta, bm, tb, accumulate);
          split += two.last_parts() > 1;
          three.run(Map(c3.data(), m, n), am, ta, bm, tb, accumulate);
          CHECK(same_bits(c1, c2));
          CHECK(same_bits(c1, c3));
          CHECK(one.last_parts() == 1);
          CHECK(two.last_parts() == two.parts_for(m, n, k));
        }
  // Every large product was split where the CPU has one of cider's kernels.
  if (Gemm<float>::kernel_for(256, 256, 256) != GemmKernel::eigen) CHECK(split >= 6 * 8);
}

TEST_CASE("layer_norm_tanh on several threads gives the bits of one thread, forward and backward") {
  ThreadPool pool(2);
  for (const bool train_scale : {true, false}) {
    INFO("scale and bias take gradients: " << train_scale);
    const Mf x = Mf::Random(256, 256), seed = Mf::Random(256, 256), gamma = Mf::Random(256, 1), beta = Mf::Random(256, 1);
    auto run = [&](ThreadPool* p) {
      Tape<float> t;
      t.set_pool(p);
      t.reset();
      const Var<float> xv = t.variable(x);
      const Var<float> gv = train_scale ? t.variable(gamma) : t.constant(gamma), bv = train_scale ? t.variable(beta) : t.constant(beta);
      const Var<float> y = layer_norm_tanh(xv, gv, bv);
      t.backward(y, seed);
      std::vector<Mf> out{Mf(y.value()), Mf(xv.grad())};
      if (train_scale) out.push_back(Mf(gv.grad())), out.push_back(Mf(bv.grad()));
      return out;
    };
    const std::vector<Mf> single = run(nullptr), threaded = run(&pool);
    REQUIRE(single.size() == threaded.size());
    for (std::size_t i = 0; i < single.size(); ++i) {
      INFO("output " << i);
      CHECK(same_bits(single[i], threaded[i]));
    }
  }
}

TEST_CASE("an RLPD learner on 2 threads makes the same parameters as on 1, and the same again") {
  const int obs = 64, act = 6;
  const ObservationSpec spec{obs, {}};
  ReplayBuffer online(spec, act, 4000), demo(spec, act, 1000);
  std::mt19937_64 rng(3);
  fill(online, 4000, obs, act, rng);
  fill(demo, 600, obs, act, rng);
  auto learner = [&](int threads) {
    RlpdConfig cfg;
    cfg.model.trunk_features = 128;
    cfg.model.actor_trunk.hidden = {128, 128};
    cfg.model.critic_mlp.hidden = {128, 128};
    cfg.bc_weight = 1;
    cfg.threads = threads;
    return std::make_unique<Rlpd<float>>(spec, act, cfg, 11);
  };
  auto one = learner(1), two = learner(2), two_again = learner(2);
  CHECK(one->pool() == nullptr);
  REQUIRE(two->pool() != nullptr);
  CHECK(two->pool()->threads() == 2);
  for (int step = 0; step < 12; ++step) {
    const RlpdStats s1 = one->step(online, demo), s2 = two->step(online, demo);
    two_again->step(online, demo);
    CHECK(s1.critic_loss == s2.critic_loss);
    CHECK(s1.actor_loss == s2.actor_loss);
  }
  CHECK(same_params(one->model().store, two->model().store));
  CHECK(same_params(two->model().store, two_again->model().store));
  // and the learner did learn something: its parameters moved from a fresh initialisation's
  CHECK_FALSE(same_params(one->model().store, learner(1)->model().store));
}

TEST_CASE("a reverse-KL distillation update on the learner's threads gives the bits of one thread") {
  const int obs = 64, act = 6, batch = 256;
  const ObservationSpec spec{obs, {}};
  RlpdConfig cfg;
  cfg.model.trunk_features = 256;
  auto update = [&](int threads) {
    cfg.threads = threads;
    Rlpd<float> learner(spec, act, cfg, 5);
    ActorCritic<float>& m = learner.model();
    const GroupMask mask = cfg.routing.mask(streams::distill, m.store);
    Adam<float> adam(m.store, mask);
    Tape<float> tape;
    tape.set_pool(learner.pool());
    for (int i = 0; i < 5; ++i) {
      const Mf states = Mf::Random(obs, batch), mu = Mf::Random(act, batch), ls = Mf::Constant(act, batch, -1.f);
      tape.reset(mask);
      const Var<float> z = m.encoder.forward(tape, m.store, tape.view(states));
      const Var<float> loss = distill_loss(DistillLoss::ReverseKL, m.policy.forward(tape, m.store, z), tape.view(mu), tape.view(ls));
      tape.backward(loss);
      adam.step(m.store);
    }
    return m.store;
  };
  std::srand(1);
  const ParamStore<float> single = update(1);
  std::srand(1);
  const ParamStore<float> threaded = update(2);
  CHECK(same_params(single, threaded));
}
