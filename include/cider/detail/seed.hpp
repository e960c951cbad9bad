#pragma once
// Independent seeds derived from one run seed (splitmix64), so that every episode, evaluation
// and component draws from its own reproducible stream.

#include <cstdint>

namespace cider {

inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Seed number `index` of stream `stream` under `seed`.
inline std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  return splitmix64(splitmix64(seed ^ splitmix64(stream)) + index);
}

// Every stream a cider component derives its seeds from, in one list: two components never share
// a stream, and a new one takes a number not listed here. The numbers are part of what makes a run
// reproducible; changing one changes every run that uses it.
namespace seed_streams {
// One online training run (OnlineTrainer): episodes, demonstrations, evaluations, exploration.
constexpr std::uint64_t demonstration = 1, training = 2, evaluation = 3, policy = 4, learner = 5;
// ContinualLoop, per stage k: the stage's trainer, its archive's selection, the fresh
// initialisation of a from-scratch stage, the distillation sampler, the handed-over policy's
// archived episodes.
constexpr std::uint64_t stage_trainer = 55, stage_archive = 66, stage_initialisation = 77, distillation_sampler = 88,
                        stage_policy_episodes = 110;
// Finetune+EWC: the Fisher estimate's minibatches after stage k.
constexpr std::uint64_t ewc_fisher = 131;
// Offline baselines: Sequential BC's minibatches, TD3+BC's noise, DisCoRL's sampler (per stage) and
// its student's initialisation.
constexpr std::uint64_t offline_batches = 201, td3bc_noise = 202, offline_distillation_sampler = 203, offline_student = 204;
// The protocol's evaluation sets: task i uses stream protocol_evaluation + i.
constexpr std::uint64_t protocol_evaluation = 1000;
// Example programs: an inspection tool's episodes, the point-reach operator's noise.
constexpr std::uint64_t inspection = 0, point_reach_operator = 99;
}  // namespace seed_streams

}  // namespace cider
