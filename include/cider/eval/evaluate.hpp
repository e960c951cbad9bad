#pragma once
// Success rate of a policy over seeded episodes with no operator attached (the operator hook is
// detached for the evaluation and restored afterwards).

#include "cider/detail/seed.hpp"
#include "cider/core/env.hpp"

#include <vector>

namespace cider {

struct EvalResult {
  int episodes = 0;
  int successes = 0;
  double mean_return = 0;
  double mean_length = 0;
  double success_rate() const { return episodes ? double(successes) / episodes : 0.0; }
};

// act(observation) -> action (e.g. the deterministic mode of a PolicyRunner). Episode i starts
// from derive_seed(seed, evaluation, i). on_step(observation, action, step result) sees every
// step (e.g. to record the episodes).
template <class Act, class OnStep>
EvalResult evaluate(Env& env, Act&& act, int episodes, std::uint64_t seed, OnStep&& on_step) {
  if (episodes <= 0) throw std::invalid_argument("evaluate: episodes must be positive");
  Operator* saved = env.get_operator();
  env.set_operator(nullptr);
  EvalResult r;
  try {
    for (int e = 0; e < episodes; ++e) {
      Observation obs = env.reset(derive_seed(seed, seed_streams::evaluation, std::uint64_t(e)));
      double ret = 0;
      int steps = 0;
      bool success = false;
      for (bool done = false; !done;) {
        const Vector action = act(obs);
        const StepResult s = env.step(action);
        on_step(obs, action, s);
        ret += s.reward;
        ++steps;
        success = success || s.success;
        done = s.terminated || s.truncated;
        obs = s.observation;
      }
      ++r.episodes;
      r.successes += success ? 1 : 0;
      r.mean_return += ret;
      r.mean_length += steps;
    }
  } catch (...) {
    env.set_operator(saved);
    throw;
  }
  env.set_operator(saved);
  r.mean_return /= r.episodes;
  r.mean_length /= r.episodes;
  return r;
}

template <class Act>
EvalResult evaluate(Env& env, Act&& act, int episodes, std::uint64_t seed) {
  return evaluate(env, act, episodes, seed, [](const Observation&, const Vector&, const StepResult&) {});
}

// Success rates of `act` on one task over `sets` evaluation sets of `episodes` episodes each
// (the paper: 5 sets x 20 episodes). Set s of task i always uses the same seeds, so the entries
// S[i][k] of a success matrix are measured on the same episodes at every stage k.
template <class Act>
std::vector<double> evaluation_sets(Env& env, Act&& act, int sets, int episodes, std::uint64_t seed, std::size_t task) {
  std::vector<double> rates;
  for (int s = 0; s < sets; ++s)
    rates.push_back(evaluate(env, act, episodes, derive_seed(seed, seed_streams::protocol_evaluation + task, std::uint64_t(s))).success_rate());
  return rates;
}

}  // namespace cider
