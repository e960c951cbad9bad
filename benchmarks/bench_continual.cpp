// The continual pieces' costs. A distillation update (batch 256, obs 64, act 6, state adapter +
// actor [256, 256]) with 2, 6, 50 and 200 earlier-task archives: task-balanced sampling is O(1)
// per draw, so the update must not slow down as tasks accumulate. And the teacher-cache build
// time per archived state.
//   ./build/benchmarks/bench_continual --benchmark_repetitions=3
#include "cider/continual/distillation_step.hpp"

#include <benchmark/benchmark.h>

using namespace cider;

namespace {
constexpr int kObs = 64, kAct = 6, kPerArchive = 2000;

std::vector<Archive> synthetic_archives(int count) {
  const ObservationSpec spec{kObs, {}};
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Archive> out;
  Observation o;
  o.state.resize(kObs);
  Vector a(kAct);
  for (int t = 0; t < count; ++t) {
    Archive arc{"task" + std::to_string(t), ReplayBuffer(spec, kAct, kPerArchive), kPerArchive};
    for (int i = 0; i < kPerArchive; ++i) {
      for (int d = 0; d < kObs; ++d) o.state(d) = u(rng);
      for (int d = 0; d < kAct; ++d) a(d) = u(rng);
      arc.transitions.add(o, a, 0.0, o, false, false, false);
    }
    out.push_back(std::move(arc));
  }
  return out;
}

// Mirrors ContinualLoop::retention_update on synthetic archives and cached outputs.
void BM_DistillUpdateVsArchives(benchmark::State& state) {
  const int tasks = int(state.range(0));
  const std::vector<Archive> archives = synthetic_archives(tasks);
  ActorCritic<float> model(ObservationSpec{kObs, {}}, kAct, ActorCriticConfig{}, 2);
  TeacherCache<float> cache;
  cache.build(model.encoder, model.policy, model.store, archives, 1);
  std::vector<long long> sizes(std::size_t(tasks), kPerArchive);
  TaskSampler sampler(sizes, TaskSampling::Balanced, 3);
  const GroupMask mask = GradientRouter::preset("default").mask(streams::distill, model.store);
  Adam<float> adam(model.store, mask);
  Tape<float> tape;
  Matrix<float> s(kObs, 256), mu(kAct, 256), ls(kAct, 256);
  std::vector<Matrix<float>> no_images;
  for (auto _ : state) {
    for (Eigen::Index j = 0; j < 256; ++j) {
      const auto d = sampler.draw();
      archives[std::size_t(d.task)].transitions.copy_observation_into(s, no_images, j, d.index);
      mu.col(j) = cache.tasks()[std::size_t(d.task)].mean.col(d.index);
      ls.col(j) = cache.tasks()[std::size_t(d.task)].log_std.col(d.index);
    }
    tape.reset(mask);
    const Var<float> z = model.encoder.forward(tape, model.store, tape.view(s.data(), kObs, 256));
    const Var<float> loss = distill_loss(DistillLoss::ReverseKL, model.policy.forward(tape, model.store, z), tape.view(mu.data(), kAct, 256),
                                         tape.view(ls.data(), kAct, 256));
    tape.backward(loss);
    adam.step(model.store);
    benchmark::DoNotOptimize(loss.value().data());
  }
}
BENCHMARK(BM_DistillUpdateVsArchives)->Arg(2)->Arg(6)->Arg(50)->Arg(200)->ArgName("archives")->Unit(benchmark::kMicrosecond);

void BM_TeacherCacheBuild(benchmark::State& state) {
  const std::vector<Archive> archives = synthetic_archives(2);
  ActorCritic<float> model(ObservationSpec{kObs, {}}, kAct, ActorCriticConfig{}, 2);
  TeacherCache<float> cache;
  for (auto _ : state) cache.build(model.encoder, model.policy, model.store, archives, 1);
  state.counters["states/s"] = benchmark::Counter(double(2 * kPerArchive), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_TeacherCacheBuild)->Unit(benchmark::kMillisecond);
}  // namespace

BENCHMARK_MAIN();
