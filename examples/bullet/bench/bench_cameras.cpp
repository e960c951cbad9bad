// Rendering time of one frame of the wrist cameras on one core, per task, with the scene as the
// scripted operator leaves it halfway from the fixture's entrance to the seat: both 64x64 RGB views
// (TaskEnv::rgb_views, the RGB mode's observation cost) and the 16x16 depth image for comparison.
//   bench_bullet_cameras --benchmark_min_time=0.5

#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <benchmark/benchmark.h>

using namespace cider_bullet;

namespace {

enum class Frame { rgb_views, depth };

void BM_Frame(benchmark::State& state, TaskSpec spec, Frame frame) {
  TaskEnv env(spec);
  env.reset(1);
  for (int t = 0; t < env.max_episode_steps() && env.goal_error().along > 0.5 * spec.entry; ++t)
    if (env.step(scripted_action(env)).success) break;
  for (auto _ : state) {
    if (frame == Frame::rgb_views) {
      const std::vector<std::vector<std::uint8_t>> views = env.rgb_views();
      benchmark::DoNotOptimize(views[1].data());
    } else {
      const std::vector<std::uint8_t> image = env.depth_image();
      benchmark::DoNotOptimize(image.data());
    }
  }
  state.counters["boxes"] = static_cast<double>(env.coloured_scene().size());
  state.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

const bool registered = [] {
  for (const TaskSpec& spec : all_tasks()) {
    benchmark::RegisterBenchmark((spec.name + "/rgb64x2").c_str(), BM_Frame, spec, Frame::rgb_views)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark((spec.name + "/depth16").c_str(), BM_Frame, spec, Frame::depth)->Unit(benchmark::kMicrosecond);
  }
  return true;
}();

}  // namespace

BENCHMARK_MAIN();
