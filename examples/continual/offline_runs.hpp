#pragma once
// The offline baselines in the driver: bc (Sequential BC), td3bc and sac_offline (Sequential
// offline RL), discorl (DisCoRL). They learn from --data, the run directory of an earlier
// `--method experts` run on the same task sequence and seed, which holds every stage's
// transitions and expert policy (baselines/expert_run.hpp).

#include "baseline_options.hpp"
#include "run_config.hpp"
#include "cider/baselines/expert_run.hpp"
#include "cider/eval/report.hpp"

#include <filesystem>

inline bool is_offline_method(const std::string& method) {
  return method == "bc" || method == "td3bc" || method == "sac_offline" || method == "discorl";
}

// The gradient-step budget per stage of an offline method (what --steps sets).
inline long long& offline_steps(const std::string& method, BaselineOptions& o) {
  return method == "bc" ? o.offline.bc_steps : method == "discorl" ? o.offline.discorl_steps : o.offline.rl_steps;
}

// Refuses a --data directory that is not a finished experts run on this run's task sequence
// (config's suite, suite_tasks, order) and seed; with same_networks (DisCoRL, whose student has
// the experts' architecture) also one whose networks (config.rlpd.model) differ.
inline void check_expert_run(const std::filesystem::path& data, const cider::json& config, std::uint64_t seed, bool same_networks) {
  using cider::json;
  const std::string hint = " (--data takes the --out directory of a finished `cider_continual run --method experts` with the same --suite, "
                           "--tasks, --order and --seed)";
  if (!std::filesystem::is_directory(data)) throw std::runtime_error("--data " + data.string() + ": no such directory" + hint);
  const std::filesystem::path file = data / "report.json";
  if (!std::filesystem::exists(file)) throw std::runtime_error("--data: " + file.string() + " not found" + hint);
  const cider::RunReport r = cider::read_report(file);
  if (r.method != "experts")
    throw std::runtime_error("--data " + data.string() + " is a run of method '" + r.method + "', not of experts" + hint);
  const auto field = [](const json& c, const char* pointer) {
    const json::json_pointer p(pointer);
    return c.contains(p) ? c.at(p) : json();
  };
  const auto sequence = [&](const json& c, const std::vector<std::uint64_t>& seeds) {
    return json{{"suite", field(c, "/suite")},
                {"suite_tasks", field(c, "/suite_tasks")},
                {"order", field(c, "/order")},
                {"extra_clearance_mm", field(c, "/extra_clearance_mm")},
                {"seeds", seeds}};
  };
  const json theirs = sequence(r.config, r.seeds), mine = sequence(config, {seed});
  if (theirs != mine)
    throw std::runtime_error("--data " + data.string() + " was recorded with " + theirs.dump() + ", this run is " + mine.dump() + hint);
  const json their_model = field(r.config, "/rlpd/model"), my_model = field(config, "/rlpd/model");
  if (same_networks && their_model != my_model)
    throw std::runtime_error("--data " + data.string() + ": the experts' networks (config.rlpd.model) differ from this run's, by " +
                             json::diff(their_model, my_model).dump() +
                             "; DisCoRL's student has the experts' architecture: use the experts run's --preset and --config");
}

// Runs one offline method over the tasks with the data of an experts run; settings from cfg as
// in the paper (the same networks, batch and Adam; DisCoRL distils like CIDER) and from `o`;
// each stage's policy is saved to <policy_dir>/<kk> (OfflineRunConfig::policy_dir).
template <class T>
std::vector<cider::OfflineStageResult> run_offline(const std::string& method, const std::vector<cider::ContinualTask>& tasks,
                                                   const RunConfig& cfg, const BaselineOptions& o,
                                                   const cider::ExpertRunData<T>& data, std::uint64_t seed, cider::ProgressSink* progress,
                                                   const std::filesystem::path& policy_dir) {
  using namespace cider;
  OfflineRunConfig run;
  run.eval_sets = cfg.loop.eval_sets;
  run.eval_episodes = cfg.loop.eval_episodes;
  run.loss_log_interval = o.offline.loss_log_interval;
  run.policy_dir = policy_dir;
  if (method == "bc") {
    SequentialBcConfig c;
    c.model = cfg.loop.rlpd.model;
    c.steps = o.offline.bc_steps;
    c.batch = cfg.loop.rlpd.batch_size;
    c.adam = cfg.loop.rlpd.adam;
    c.run = run;
    SequentialBC<T> bc(tasks, data.datasets, c, seed, progress);
    return bc.run();
  }
  if (method == "td3bc" || method == "sac_offline") {
    SequentialOfflineRlConfig c;
    c.algorithm = method == "td3bc" ? OfflineRl::Td3Bc : OfflineRl::Sac;
    c.rlpd = cfg.loop.rlpd;
    c.rlpd.bc_weight = 0;  // the paper's offline SAC; its data is all demonstrations (learner.step(data, data))
    c.td3bc = o.offline.td3bc;
    c.steps = o.offline.rl_steps;
    c.run = run;
    SequentialOfflineRL<T> rl(tasks, data.datasets, c, seed, progress);
    return rl.run();
  }
  if (method == "discorl") {
    DisCoRlConfig c;
    c.model = cfg.loop.rlpd.model;
    c.steps = o.offline.discorl_steps;
    c.batch = cfg.distillation.batch;
    c.adam = cfg.distillation.adam;
    c.loss = cfg.distillation.loss;
    c.sampling = cfg.distillation.sampling;
    c.warm_start = o.offline.discorl_warm_start;
    c.run = run;
    DisCoRL<T> disco(tasks, data.datasets, data.experts, c, seed, progress);
    return disco.run();
  }
  throw std::invalid_argument("run_offline: '" + method + "' is not an offline method (bc, td3bc, sac_offline, discorl)");
}
