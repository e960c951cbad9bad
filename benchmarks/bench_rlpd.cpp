// One RLPD learner step (2 critic updates + 1 actor/temperature update, each on a fresh batch of
// 128 online + 128 demo transitions): batch 256, obs 64, act 6, 256x256 actor and twin LayerNorm
// critics. Arg 0: no encoder trunk (the state feeds the heads, the reference configuration);
// arg 256: the Linear(256) -> LayerNorm -> tanh state adapter of CIDER in front. threads: the
// learner's threads (RlpdConfig::threads; the same results on every count).
//   ./build/benchmarks/bench_rlpd --benchmark_repetitions=5
#include "cider/algo/rlpd.hpp"

#include <benchmark/benchmark.h>

using namespace cider;

namespace {
constexpr int kObs = 64, kAct = 6, kBatch = 256, kHidden = 256;

void fill(ReplayBuffer& buf, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  Observation o, next;
  o.state.resize(kObs);
  next.state.resize(kObs);
  Vector a(kAct);
  for (int i = 0; i < n; ++i) {
    for (int d = 0; d < kObs; ++d) o.state(d) = u(rng), next.state(d) = u(rng);
    for (int d = 0; d < kAct; ++d) a(d) = 0.9f * u(rng);
    buf.add(o, a, i % 10 == 0 ? 1.0 : 0.0, next, i % 10 == 0, false, false);
  }
}

// GEMM FLOPs of one learner step, counted layer by layer (forward 2*B*in*out per linear layer;
// backward dW the same where the stream trains the layer, dX where a gradient must flow on). A
// critic's first layer reads (features; action) as two column blocks of its weight
// (linear_concat), so its dX covers only the part that takes a gradient.
double learner_step_flops(int trunk) {
  const double b = kBatch, h = kHidden, z = trunk > 0 ? trunk : kObs;
  auto lin = [&](double in, double out) { return 2 * b * in * out; };
  const double enc = trunk > 0 ? lin(kObs, trunk) : 0;
  const double pol = lin(z, h) + lin(h, h) + lin(h, 2 * kAct);
  const double q1 = lin(z + kAct, h), q_rest = lin(h, h) + lin(h, 1);
  const double critic = 2 * (q1 + q_rest);
  const double critic_update = (2 * enc + pol + critic)            // TD target: encoders, policy, target critics
                               + (enc + critic)                    // forward
                               + critic                            // dW of both critics
                               + 2 * q_rest + (trunk > 0 ? 2 * lin(z, h) : 0)  // dX (layer 1: features only, to reach the encoder)
                               + enc;                              // dW of the encoder trunk
  const double actor_update = (enc + pol + critic)                 // forward
                              + 2 * (q_rest + lin(kAct, h))        // dX through the critics to the action only
                              + pol + (pol - lin(z, h));           // policy dW, dX (not into the frozen encoding)
  return 2 * critic_update + actor_update;
}

void BM_LearnerStep(benchmark::State& state) {
  const int trunk = int(state.range(0));
  RlpdConfig cfg;
  cfg.model.trunk_features = trunk;
  cfg.threads = int(state.range(1));
  const ObservationSpec spec{kObs, {}};
  Rlpd<float> learner(spec, kAct, cfg, 1);
  ReplayBuffer online(spec, kAct, 20000), demo(spec, kAct, 5000);
  std::mt19937_64 rng(2);
  fill(online, 20000, rng);
  fill(demo, 2000, rng);
  for (int i = 0; i < 5; ++i) learner.step(online, demo);  // warm-up: tapes and GEMM buffers reach their sizes
  for (auto _ : state) benchmark::DoNotOptimize(learner.step(online, demo).critic_loss);
  const double flops = learner_step_flops(trunk);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["MFLOP"] = flops * 1e-6;
}
BENCHMARK(BM_LearnerStep)->ArgsProduct({{0, 256}, {1, 2}})->ArgNames({"trunk", "threads"})->Unit(benchmark::kMillisecond);
}  // namespace

BENCHMARK_MAIN();
