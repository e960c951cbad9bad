// Control steps per second of each Bullet task on one core, in every observation mode, for three
// drivers: the noisy scripted operator (approach, insertion, seating; reset on success), uniformly
// random twists (mostly free space), and "seated": the operator to success followed by 100 steps
// of random twists against the fixture (contact nearly every step). Resets are included.
//   bench_bullet_tasks --benchmark_min_time=1

#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <benchmark/benchmark.h>

using namespace cider_bullet;

namespace {

enum class Driver { operator_, random, seated };

void BM_ControlStep(benchmark::State& state, TaskSpec spec, ObservationMode mode, Driver driver) {
  TaskEnvConfig c;
  c.mode = mode;
  TaskEnv env(spec, c);
  Rng rng(1);
  std::uint64_t seed = 0;
  env.reset(seed);
  cider::Vector random(6);
  std::int64_t contact_steps = 0;
  int after_success = -1;  // seated driver: random steps taken since the success, -1 before it
  for (auto _ : state) {
    cider::Vector a;
    if (driver == Driver::operator_ || (driver == Driver::seated && after_success < 0)) {
      a = scripted_action(env, 0.2, rng);
    } else {
      for (int i = 0; i < 6; ++i) random[i] = static_cast<float>(rng.uniform(-1, 1));
      a = random;
    }
    const cider::StepResult r = env.step(a);
    contact_steps += r.info.at("contact_force_N") > 0;
    benchmark::DoNotOptimize(r.observation.state.data());
    if (driver == Driver::seated && after_success >= 0) ++after_success;
    if (driver == Driver::seated && r.success && after_success < 0) after_success = 0;
    const bool done = driver == Driver::seated ? (after_success >= 100 || (after_success < 0 && r.truncated))
                                               : (r.terminated || r.truncated);
    if (done) {
      env.reset(++seed);
      after_success = -1;
    }
  }
  state.counters["steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["contact_frac"] = static_cast<double>(contact_steps) / static_cast<double>(state.iterations());
}

const bool registered = [] {
  for (const TaskSpec& spec : all_tasks())
    for (ObservationMode mode : {ObservationMode::perception, ObservationMode::depth, ObservationMode::rgb})
      for (Driver d : {Driver::operator_, Driver::random, Driver::seated}) {
        const char* driver = d == Driver::operator_ ? "operator" : d == Driver::random ? "random" : "seated";
        const char* observation = mode == ObservationMode::perception ? "perception"
                                  : mode == ObservationMode::depth    ? "depth16"
                                                                      : "rgb64x2";
        const std::string name = spec.name + "/" + observation + "/" + driver;
        benchmark::RegisterBenchmark(name.c_str(), BM_ControlStep, spec, mode, d)->Unit(benchmark::kMicrosecond);
      }
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
