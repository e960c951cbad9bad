// Trains the RLPD learner with a scripted operator on one PointReach task (plain C++ dynamics)
// and prints the evaluation curve. Example:
//   cider_point_reach --task 0 --seed 1 --steps 3000
#include "cider/algo/online_trainer.hpp"
#include "cider/env/point_reach.hpp"

#include <CLI/CLI.hpp>

#include <filesystem>

int main(int argc, char** argv) {
  CLI::App app{"RLPD with a scripted operator on a PointReach task"};
  int task = 0, tasks = 3, hidden = 256, batch = 256, demos = 15, eval_episodes = 20;
  std::uint64_t seed = 1;
  long long steps = 3000, eval_interval = 500;
  std::string checkpoint, resume, report;
  bool no_learning = false;
  app.add_option("--task", task, "task index k (goal at angle 2 pi k / tasks)")->check(CLI::NonNegativeNumber);
  app.add_option("--tasks", tasks, "number of tasks in the family")->check(CLI::PositiveNumber);
  app.add_option("--seed", seed, "run seed");
  app.add_option("--steps", steps, "env-step budget")->check(CLI::PositiveNumber);
  app.add_option("--hidden", hidden, "width of every hidden layer")->check(CLI::PositiveNumber);
  app.add_option("--batch", batch, "batch size (half online, half demos)")->check(CLI::Range(2, 65536));
  app.add_option("--demos", demos, "operator demonstrations")->check(CLI::NonNegativeNumber);
  app.add_option("--eval-interval", eval_interval, "env steps between evaluations")->check(CLI::PositiveNumber);
  app.add_option("--eval-episodes", eval_episodes, "episodes per evaluation")->check(CLI::PositiveNumber);
  app.add_option("--checkpoint", checkpoint, "checkpoint directory (written at episode ends)");
  app.add_option("--resume", resume, "checkpoint directory to continue from");
  app.add_option("--report", report, "write the result as JSON here");
  app.add_flag("--no-learning", no_learning, "collect data but never update (a baseline that must fail)");
  CLI11_PARSE(app, argc, argv);
  if (task >= tasks) {
    std::cerr << "--task must be below --tasks\n";
    return 2;
  }

  try {
    cider::PointReach env(cider::point_reach_task(task, tasks), {}, "point_reach/" + std::to_string(task));
    cider::PointReachOperator op(env, cider::derive_seed(seed, cider::seed_streams::point_reach_operator, 0));
    cider::RlpdConfig rc;
    rc.batch_size = batch;
    rc.target_entropy = -double(env.action_dim()) / 2;
    rc.model.trunk_features = hidden;
    rc.model.actor_trunk.hidden = {hidden, hidden};
    rc.model.critic_mlp.hidden = {hidden, hidden};
    cider::Rlpd<float> learner(env.observation_spec(), env.action_dim(), rc, seed);
    cider::TrainerConfig tc;
    tc.demonstrations = demos;
    tc.max_env_steps = steps;
    tc.eval_interval = eval_interval;
    tc.eval_episodes = eval_episodes;
    tc.log_interval = eval_interval;
    tc.learner_steps_per_env_step = no_learning ? 0 : 1;
    tc.checkpoint_dir = checkpoint;
    cider::StreamProgress progress(std::cerr);
    cider::OnlineTrainer<float> trainer(env, &op, learner, tc, seed, &progress);
    if (!resume.empty()) trainer.resume(resume);
    const cider::TrainerState& s = trainer.run();
    std::cout << "solved " << (s.solved ? "yes" : "no") << " at env step " << s.solved_at << ", " << s.env_steps
              << " env steps, " << s.episodes << " episodes, " << s.interventions << " interventions, " << s.wall_seconds
              << " s\n";
    if (!report.empty()) {
      cider::json j{{"task", task}, {"seed", seed}, {"solved", s.solved}, {"solved_at", s.solved_at}, {"env_steps", s.env_steps},
                    {"episodes", s.episodes}, {"interventions", s.interventions}, {"wall_seconds", s.wall_seconds}};
      for (const auto& p : s.curve) j["curve"].push_back({p.env_steps, p.success});
      const std::filesystem::path out(report);
      if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
      cider::write_json_file(out, j);
    }
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
