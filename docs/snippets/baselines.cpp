// User guide, section 12: the baselines as library pieces, on two PointReach tasks.
#include <cider/continual/continual_loop.hpp>
#include <cider/continual/methods.hpp>
#include <cider/baselines/expert_run.hpp>
#include <cider/baselines/offline.hpp>
#include <cider/baselines/offline_report.hpp>
#include <cider/tools/report_figures.hpp>
#include <cider/testing/point_reach_tasks.hpp>

#include <cstdio>
#include <filesystem>

using namespace cider;
namespace fs = std::filesystem;

RlpdConfig small_rlpd() {  // narrow networks and small batches: this program shows calls, not results
  RlpdConfig c;
  c.model.trunk_features = 32;
  c.model.actor_trunk.hidden = {32, 32};
  c.model.critic_mlp.hidden = {32, 32};
  c.batch_size = 64;
  c.target_entropy = -1.0;
  return c;
}

ContinualConfig finetune_config() {
  ContinualConfig c;
  c.rlpd = small_rlpd();
  c.trainer.max_env_steps = 800;
  c.trainer.eval_interval = 200;
  c.trainer.eval_episodes = 10;
  c.trainer.log_interval = 0;
  c.eval_sets = 1;
  c.eval_episodes = 10;
  return c;
}

void print(const char* method, const std::vector<OfflineStageResult>& stages) {
  std::printf("%-12s S[.][1] =", method);
  for (const std::vector<double>& sets : stages.back().eval_sets) std::printf(" %.2f", mean_of(sets));
  const OfflineStageResult& last = stages.back();
  std::printf("  (%lld gradient steps on %lld transitions in stage 1)\n", last.gradient_steps, last.training_transitions);
}

int main() {
  const std::uint64_t seed = 3;
  fs::remove_all("runs");
  PointReachTasks reach(2);  // owns the envs and operators: must outlive the runs
  const std::vector<std::string> names{"reach0", "reach1"};

  // Independent experts, every transition archived: the data of the offline baselines.
  {
    ContinualConfig c = finetune_config();
    c.scratch_every_stage = true;  // each stage starts from a fresh initialisation
    c.archive.capacity = 0;        // unbounded archives
    ContinualLoop<float> experts(reach.tasks(), methods::finetune<float>(), c, seed, "runs/experts", nullptr);
    auto snapshots = std::make_shared<std::vector<PolicySnapshot<float>>>();  // each stage's policy, also saved to experts/kk
    experts.set_hooks(expert_snapshot_hooks(snapshots));
    experts.run();
  }
  const ExpertRunData<float> data = load_expert_run<float>("runs/experts", names, /*with_experts=*/true);

  // Sequential BC on each task's intervention and demonstration transitions.
  SequentialBcConfig bc;
  bc.model = small_rlpd().model;
  bc.steps = 500;
  bc.batch = 64;
  bc.run.eval_sets = 1;
  bc.run.eval_episodes = 10;
  bc.run.loss_log_interval = 0;
  SequentialBC<float> bc_method(reach.tasks(), data.datasets, bc, seed, nullptr);  // data.datasets must outlive it
  const std::vector<OfflineStageResult>& bc_stages = bc_method.run();
  print("SequentialBC", bc_stages);

  // Sequential TD3+BC on all of each task's transitions.
  SequentialOfflineRlConfig rl;
  rl.algorithm = OfflineRl::Td3Bc;  // or OfflineRl::Sac
  rl.rlpd = small_rlpd();
  rl.steps = 500;
  rl.run = bc.run;
  SequentialOfflineRL<float> rl_method(reach.tasks(), data.datasets, rl, seed, nullptr);
  print("TD3+BC", rl_method.run());

  // DisCoRL: distil experts 0..k into one fresh student after each stage.
  DisCoRlConfig dc;
  dc.model = small_rlpd().model;  // must be the experts' architecture
  dc.steps = 600;
  dc.batch = 64;
  dc.run = bc.run;
  DisCoRL<float> disco(reach.tasks(), data.datasets, data.experts, dc, seed, nullptr);
  const std::vector<OfflineStageResult>& disco_stages = disco.run();
  print("DisCoRL", disco_stages);
  std::printf("DisCoRL reverse KL to expert 0: %.4f\n", disco_stages[1].metrics.at("kl/reach0"));

  // Finetune+EWC: the online loop with the EWC penalty on the actor as its regulariser.
  EwcConfig ewc;  // lambda 1, as in the paper
  ewc.fisher = FisherConfig{200, 64};  // minibatches, batch (the paper: 1000 x 256)
  auto regulariser = std::make_shared<EwcRegulariser<float>>(ewc);  // kept to look at its penalty
  ContinualMethod<float> finetune_ewc = methods::finetune<float>();  // what methods::ewc(ewc) composes
  finetune_ewc.regulariser = regulariser;
  ContinualLoop<float> ewc_run(reach.tasks(), finetune_ewc, finetune_config(), seed, "runs/ewc", nullptr);
  ewc_run.run();
  const EwcPenalty<float>& penalty = regulariser->penalty();
  std::printf("EWC: %zu consolidated tasks, penalty at the last actor update %.3g\n", penalty.tasks(), penalty.last_value());

  // Offline runs make the same RunReport as online ones; the training details go beside it.
  const RunReport report = make_run_report("bc", json{{"data", "runs/experts"}}, seed, names, bc_stages, bc.run.eval_sets,
                                           bc.run.eval_episodes);
  write_report(report, "runs/bc");
  write_json_file("runs/bc/offline_stages.json", offline_stages_json(bc_stages));

  const bool data_ok = data.datasets.size() == 2 && data.experts.size() == 2;
  const bool runs_ok = bc_stages.size() == 2 && bc_stages[1].eval_sets.size() == 2 && disco_stages[1].metrics.count("kl/reach1") == 1;
  const bool reports_ok = penalty.tasks() == 2 && report.success.completed_stages() == 2;
  const bool ok = data_ok && runs_ok && reports_ok;
  return ok ? 0 : 1;
}
