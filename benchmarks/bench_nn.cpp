// Micro-benchmarks of the foundation: MLP forward+backward, one distillation update, batch-1 act(),
// Gemm<float> on the main shapes.
// Run single-threaded on a Release build: ./build/benchmarks/bench_nn --benchmark_repetitions=5
#include "cider/autodiff/gemm.hpp"
#include "cider/losses/distill.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/policy_runner.hpp"
#include "cider/optim/adam.hpp"
#include "cider/routing/gradient_router.hpp"

#include <benchmark/benchmark.h>

#include <cstdint>
#include <vector>

using namespace cider;
using Mf = Matrix<float>;

namespace {
constexpr int kBatch = 256, kObs = 64, kAct = 6, kHidden = 256;

void set_gflops(benchmark::State& state, double flops_per_iteration) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops_per_iteration * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["MFLOP"] = flops_per_iteration * 1e-6;
}
double gemm_flops(double m, double n, double k) { return 2 * m * n * k; }

// Two [Linear(256) -> LayerNorm -> tanh] layers on a constant 256 x 256 input, loss = mean(output).
// GEMM FLOPs: forward 2 layers, backward dW for both and dX for the second: 5 x 2*256^3.
void BM_MlpForwardBackward(benchmark::State& state) {
  ParamStore<float> store;
  std::mt19937_64 rng(1);
  Mlp<float> mlp(store, "mlp", "mlp", kHidden, MlpConfig{{kHidden, kHidden}, true, Activation::Tanh, 0}, rng);
  const Mf x = Mf::Random(kHidden, kBatch);
  Tape<float> tape;
  for (auto _ : state) {
    tape.reset(GroupMask::all());
    tape.backward(mean(mlp.forward(tape, store, tape.view(x.data(), kHidden, kBatch))));
    store.zero_grad(0);
    benchmark::DoNotOptimize(store.grads(0).data());
  }
  set_gflops(state, 5 * gemm_flops(kHidden, kBatch, kHidden));
}
BENCHMARK(BM_MlpForwardBackward)->Unit(benchmark::kMicrosecond);

// One reverse-KL distillation update on batch 256, obs 64, act 6: an optional state trunk
// Linear(64 -> trunk) -> LayerNorm -> tanh (the adapter CIDER's distillation stream also updates),
// the actor [256, 256] (LayerNorm + tanh), mean and log-std heads (6 + 6), KL to cached teacher
// outputs, backward, Adam. GEMM FLOPs: forward 2*B*(in*256 [+ 256*256 with the trunk] + 256*256 +
// 256*12); backward dW the same, dX for all but the first layer.
void distill_update(benchmark::State& state, int trunk) {
  ThreadPool pool(int(state.range(0)));
  ParamStore<float> store;
  std::mt19937_64 rng(2);
  EncoderConfig ec;
  ec.state_dim = kObs;
  ec.trunk_features = trunk;
  Encoder<float> encoder(store, groups::encoder, ec, rng);
  GaussianPolicy<float> policy(store, groups::actor, encoder.out_features(), PolicyConfig{}, rng);
  const GroupMask mask = GradientRouter::preset("default").mask(streams::distill, store);
  Adam<float> adam(store, mask);
  const Mf states = Mf::Random(kObs, kBatch), teacher_mu = Mf::Random(kAct, kBatch),
           teacher_ls = Mf::Constant(kAct, kBatch, -1.f);
  Tape<float> tape;
  tape.set_pool(&pool);
  for (auto _ : state) {
    tape.reset(mask);
    const Var<float> z = encoder.forward(tape, store, tape.view(states));
    const Var<float> loss = distill_loss(DistillLoss::ReverseKL, policy.forward(tape, store, z), tape.view(teacher_mu), tape.view(teacher_ls));
    tape.backward(loss);
    adam.step(store);
    benchmark::DoNotOptimize(store.values(store.require_group(groups::actor)).data());
  }
  const int layers = trunk > 0 ? 2 : 1;  // 256 x 256 layers
  const double fwd = gemm_flops(kHidden, kBatch, kObs) + layers * gemm_flops(kHidden, kBatch, kHidden) +
                     gemm_flops(2 * kAct, kBatch, kHidden);
  const double dx = layers * gemm_flops(kHidden, kBatch, kHidden) + gemm_flops(kHidden, kBatch, 2 * kAct);
  set_gflops(state, 2 * fwd + dx);
}
void BM_DistillUpdate(benchmark::State& state) { distill_update(state, 0); }
void BM_DistillUpdateWithEncoder(benchmark::State& state) { distill_update(state, kHidden); }
BENCHMARK(BM_DistillUpdate)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_DistillUpdateWithEncoder)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond);

// Batch-1 act() on a 64-D state: encoder trunk + actor; deterministic (arg 1) or stochastic (arg 0).
void BM_Act(benchmark::State& state) {
  ParamStore<float> store;
  std::mt19937_64 rng(4);
  EncoderConfig ec;
  ec.state_dim = kObs;
  Encoder<float> encoder(store, groups::encoder, ec, rng);
  GaussianPolicy<float> policy(store, groups::actor, encoder.out_features(), PolicyConfig{}, rng);
  PolicyRunner<float> runner(encoder, policy, store, 5);
  Observation obs;
  obs.state = Vector::Random(kObs);
  const bool deterministic = state.range(0) == 1;
  for (auto _ : state) benchmark::DoNotOptimize(runner.act(obs, deterministic).data());
}
BENCHMARK(BM_Act)->Arg(1)->Arg(0)->ArgName("deterministic")->Unit(benchmark::kMicrosecond);

// Gemm<float>::run on the network's main shapes: C (m x n) = op(A) op(B) with inner size k, with
// the kernel Gemm picks on this CPU (eigen = 0) or with Eigen's (eigen = 1), side by side.
// Args: m, n, k, trans_a, trans_b, eigen.
void BM_Gemm(benchmark::State& state) {
  const Eigen::Index m = state.range(0), n = state.range(1), k = state.range(2);
  const bool trans_a = state.range(3) != 0, trans_b = state.range(4) != 0;
  const GemmKernel kernel = state.range(5) != 0 ? GemmKernel::eigen : Gemm<float>::kernel_for(m, n, k);
  const Mf a = trans_a ? Mf::Random(k, m) : Mf::Random(m, k), b = trans_b ? Mf::Random(n, k) : Mf::Random(k, n);
  Mf c = Mf::Zero(m, n);
  Gemm<float> gemm;
  using ConstMap = Gemm<float>::ConstMap;
  for (auto _ : state) {
    gemm.run(kernel, Gemm<float>::Map(c.data(), m, n), ConstMap(a.data(), a.rows(), a.cols()), trans_a,
             ConstMap(b.data(), b.rows(), b.cols()), trans_b, false);
    benchmark::DoNotOptimize(c.data());
  }
  state.SetLabel(kernel == GemmKernel::avx512 ? "avx512" : kernel == GemmKernel::avx2 ? "avx2" : "eigen");
  set_gflops(state, gemm_flops(m, n, k));
}
void gemm_shapes(benchmark::internal::Benchmark* b) {
  const std::vector<std::vector<std::int64_t>> shapes = {
      {256, 256, 256, 0, 0}, {256, 256, 256, 0, 1}, {256, 256, 256, 1, 0}, {256, 256, 64, 0, 0}, {256, 256, 64, 0, 1},
      {64, 256, 256, 1, 0},  {12, 256, 256, 0, 0},  {256, 256, 12, 1, 0},  {256, 128, 262, 0, 0}, {256, 64, 256, 0, 1},
      {256, 256, 6, 0, 0},   {256, 6, 256, 0, 1},   {6, 256, 256, 1, 0}};
  for (const auto& shape : shapes)
    for (const std::int64_t eigen : {0, 1}) {
      std::vector<std::int64_t> args = shape;
      args.push_back(eigen);
      b->Args(args);
    }
}
BENCHMARK(BM_Gemm)->ArgNames({"m", "n", "k", "ta", "tb", "eigen"})->Apply(gemm_shapes)->Unit(benchmark::kMicrosecond);
}  // namespace

BENCHMARK_MAIN();
