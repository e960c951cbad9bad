// User guide, section 11: the pieces of Interactive Distillation used by hand: archives, the
// teacher cache, task-balanced sampling and a distillation loss on the student's own stream.
#include <cider/algo/actor_critic.hpp>
#include <cider/continual/distillation_step.hpp>
#include <cider/algo/observation_batch.hpp>
#include <cider/algo/teacher_cache.hpp>
#include <cider/data/task_sampler.hpp>
#include <cider/env/point_reach.hpp>
#include <cider/losses/distill.hpp>
#include <cider/optim/adam.hpp>

#include <cstdio>
#include <filesystem>

using namespace cider;
namespace fs = std::filesystem;

// `episodes` episodes of the operator (demonstrate = true) or of uniform random actions into `buffer`.
void record(PointReach& env, PointReachOperator& op, bool demonstrate, int episodes, std::uint64_t seed, ReplayBuffer& buffer) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int e = 0; e < episodes; ++e) {
    Observation obs = env.reset(seed + e);
    op.on_reset(obs, seed + e);
    for (bool done = false; !done;) {
      Vector a(2);
      a << u(rng), u(rng);
      const StepResult s = env.step(demonstrate ? *op.demonstrate(obs) : a);
      buffer.add(obs, s.action, s.reward, s.observation, s.terminated, s.truncated, demonstrate);
      done = s.terminated || s.truncated;
      obs = s.observation;
    }
  }
}

int main() {
  fs::remove_all("archives");
  fs::remove_all("teacher_cache");

  // 1. Archives: a bounded, uniformly chosen subset of each finished task's transitions, on disk.
  ArchiveStore store("archives");
  for (int k = 0; k < 2; ++k) {
    PointReach env(point_reach_task(k, 3));
    PointReachOperator op(env, 10 + k);
    ReplayBuffer online(env.observation_spec(), 2, 5000), demo(env.observation_spec(), 2, 5000);
    record(env, op, false, 10, 100 * k, online);  // 10 random episodes of 40 steps
    record(env, op, true, 10, 100 * k + 50, demo);
    ArchiveConfig cap;
    cap.capacity = 300;  // transitions kept per task (0: all); capacity_bytes bounds the size too
    const Archive& a = store.add(make_archive("reach" + std::to_string(k), {{&online, online.size()}, {&demo, demo.size()}}, cap,
                                              /*seed=*/k));  // written to archives/0k-reachk/
    std::printf("archive %s: %lld of %lld transitions\n", a.task.c_str(), (long long)a.transitions.size(), a.source_transitions);
  }
  ArchiveStore reloaded("archives");
  reloaded.load();  // every archive under the root, in order, validated
  if (reloaded.size() != 2 || reloaded[1].transitions.states() != store[1].transitions.states()) return 1;
  const std::vector<Archive>& archives = reloaded.archives();

  // 2. The frozen teacher's outputs on every archived state, keyed by a hash of its parameters.
  ActorCriticConfig arch;
  arch.trunk_features = 32;
  arch.actor_trunk.hidden = {32, 32};
  arch.critic_mlp.hidden = {32, 32};
  const ObservationSpec spec = archives[0].transitions.spec();
  ActorCritic<float> teacher(spec, 2, arch, /*seed=*/1), student(spec, 2, arch, /*seed=*/2);
  const std::uint64_t hash = parameter_hash(teacher.store, {groups::encoder, groups::actor});
  TeacherCache<float> cache;
  if (!cache.load("teacher_cache", hash, archives)) {  // false: missing, or built by another teacher / other archives
    cache.build(teacher.encoder, teacher.policy, teacher.store, archives, hash);
    cache.save("teacher_cache");
  }
  TeacherCache<float> again;
  if (!again.load("teacher_cache", hash, archives) || again.tasks()[1].mean != cache.tasks()[1].mean) return 1;

  // 3. Task-balanced draws: a task uniformly, then an entry of its archive uniformly.
  TaskSampler sampler({archives[0].transitions.size(), archives[1].transitions.size()}, TaskSampling::Balanced, /*seed=*/5);

  // 4. The distillation stream: its own mask (encoder + actor under "default") and Adam. Each
  //    update draws a balanced batch, gathers the states and the teacher's outputs, and steps.
  const GroupMask mask = GradientRouter::preset("default").mask(streams::distill, student.store);
  Adam<float> adam(student.store, mask, AdamConfig{1e-3});
  DistillationStep<float> distill;
  double first = 0, last = 0;
  for (int step = 0; step < 300; ++step) {
    const double loss = distill.update(student, adam, mask, DistillLoss::ReverseKL, sampler, archives, cache.tasks(), /*batch=*/128);
    (step == 0 ? first : last) = loss;
  }
  std::printf("reverse KL to the teacher: %.4f -> %.4f\n", first, last);

  // The other losses (ablations) on the first 128 states of archive 0, all 1x1, on a tape of their
  // own and through a const store (no gradients). The KLs and MSE vanish when the student equals
  // the teacher; NLL, a negative log-density, does not.
  ObservationBatch<float> states;
  states.resize(spec, 128);
  for (int j = 0; j < 128; ++j) states.set(archives[0].transitions, j, j);
  const Matrix<float> mean = cache.tasks()[0].mean.leftCols(128), log_std = cache.tasks()[0].log_std.leftCols(128);
  const ParamStore<float>& frozen = student.store;
  Tape<float> probe;
  for (const DistillLoss kind : {DistillLoss::ForwardKL, DistillLoss::NLL, DistillLoss::MSE}) {
    probe.reset();
    const GaussianParams<float> p = student.policy.forward(probe, frozen, states.features(probe, student.encoder, frozen));
    const Var<float> value = distill_loss(kind, p, probe.view(mean), probe.view(log_std));
    std::printf("%s: %.4f\n", to_string(kind).c_str(), value.value()(0, 0));
  }
  return last < 0.2 * first ? 0 : 1;
}
