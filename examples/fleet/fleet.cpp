// One task's human-in-the-loop RLPD run split into a learner process and N actor processes that
// talk over ZeroMQ (cider::fleet). The learner stores the actors' episodes, runs learner steps,
// publishes parameters and evaluates; each actor runs the task's environment with the scripted
// operator attached, acting with the newest parameters it has.
//
//   cider_fleet run --suite point_reach --task 0 --actors 2 --steps 4000 --out runs/fleet-pr
//   cider_fleet run --suite bullet --task 0 --actors 1 --preset quick --out runs/fleet-socket
//   cider_fleet learner --endpoint tcp://0.0.0.0:5557 ...   (actors started elsewhere)
//   cider_fleet actor --endpoint tcp://learner-host:5557 --id 3 ...
//   cider_fleet keygen --out keys --name robot1              (CurveZMQ key pair)
//
// `run` starts the actors itself (this binary, subcommand `actor`) on loopback. Actor 0 records
// the operator's demonstrations first, as the single-process trainer does. The run ends when the
// learner has stored --steps online transitions; the learner then tells the actors to stop and
// writes <out>/fleet_report.json (wall time, env and learner steps, curve, transport counters).
// With --out the learner saves itself into <out>/learner every --save-every env steps and
// acknowledges episodes only once saved; re-running the learner with the same --out resumes there
// (the evaluation curve of the report restarts), and the actors resend what was not acknowledged.
#include "cider/eval/evaluate.hpp"
#include "actor_process.hpp"
#include "suites.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <thread>

namespace {

using namespace cider;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string suite = "point_reach";
  int tasks = 3;
  int task = 0;
  std::string preset = "paper";
  std::uint64_t seed = 1;
  long long steps = 0;  // 0: the preset's
  int actors = 1;
  std::string endpoint = "tcp://127.0.0.1:5557";
  double ratio = 1.0;   // at most this many learner steps per stored env step
  long long publish_every = 10;
  int chunk = 50;
  int demonstrations = 15;
  long long eval_interval = 0;  // 0: the preset's
  int eval_episodes = 20;
  std::string out;
  std::uint32_t id = 0;
  long long lag = -1;   // actor: ActorConfig::max_backlog (-1: off; `run` passes publish_every)
  long long save_every = 1000;  // learner: env steps between saves into <out>/learner (with --out)
  fleet::CurveConfig curve;
};

RlpdConfig rlpd_config(const Options& o, const SuiteInfo& info) {
  RlpdConfig c;
  c.target_entropy = info.target_entropy;
  c.bc_weight = info.bc_weight;
  return with_preset(c, info.presets(o.preset));
}

long long budget(const Options& o, const SuiteInfo& info) {
  if (o.steps > 0) return o.steps;
  const long long preset_steps = info.presets(o.preset).steps;
  return preset_steps > 0 ? preset_steps : TrainerConfig{}.max_env_steps;
}

struct Task {
  Suite suite;
  Env* env;
  Operator* op;
  std::string name;
};
Task make_task(const Options& o) {
  Task t{make_suite(o.suite, o.suite == "point_reach" ? o.tasks : 6, ""), nullptr, nullptr, ""};
  if (o.task < 0 || o.task >= int(t.suite.envs.size()))
    throw std::invalid_argument("--task: expected 0.." + std::to_string(t.suite.envs.size() - 1) + ", found " + std::to_string(o.task));
  t.env = t.suite.envs[std::size_t(o.task)].get();
  t.op = t.suite.operators[std::size_t(o.task)].get();
  t.name = t.suite.names[std::size_t(o.task)];
  return t;
}

// ------------------------------------------------------------------------------------------------
// actor process

int run_actor(const Options& o) {
  Task task = make_task(o);
  const RlpdConfig rc = rlpd_config(o, task.suite.info);
  fleet::ActorConfig ac;
  ac.endpoint = o.endpoint;
  ac.actor_id = o.id;
  ac.chunk = std::uint32_t(o.chunk);
  ac.curve = o.curve;
  ac.max_backlog = o.lag;
  fleet::FleetActor<float> actor(ac, task.env->observation_spec(), task.env->action_dim(), rc.model, o.seed);
  examples::ActorLoop loop;
  loop.name = "actor " + std::to_string(o.id);
  loop.demonstrations = o.id == 0 ? o.demonstrations : 0;  // actor 0 records them, as OnlineTrainer does
  loop.seed = o.seed;
  loop.actor_id = o.id;
  return examples::run_actor_loop(actor, *task.env, task.op, loop);
}

// ------------------------------------------------------------------------------------------------
// learner process

std::vector<pid_t> spawn_actors(const Options& o, const std::string& endpoint) {
  std::vector<pid_t> pids;
  for (int i = 0; i < o.actors; ++i)
    pids.push_back(examples::spawn_self({"actor", "--endpoint", endpoint, "--id", std::to_string(i), "--suite", o.suite, "--tasks",
                                         std::to_string(o.tasks), "--task", std::to_string(o.task), "--preset", o.preset, "--seed",
                                         std::to_string(o.seed), "--chunk", std::to_string(o.chunk), "--demonstrations",
                                         std::to_string(o.demonstrations), "--lag",
                                         std::to_string(o.lag < 0 && o.ratio > 0 ? o.publish_every : o.lag)}));
  return pids;
}

int run_learner(const Options& o, bool spawn) {
  Task task = make_task(o);
  const RlpdConfig rc = rlpd_config(o, task.suite.info);
  const long long steps = budget(o, task.suite.info);
  const long long eval_interval = o.eval_interval > 0 ? o.eval_interval : std::max(1LL, steps / 10);
  Rlpd<float> learner(task.env->observation_spec(), task.env->action_dim(), rc, o.seed);
  fleet::LearnerConfig lc;
  lc.endpoint = o.endpoint;
  lc.publish_every = o.publish_every;
  lc.max_learner_steps_per_env_step = o.ratio;
  lc.curve = o.curve;
  const std::string save_dir = o.out.empty() ? std::string() : (std::filesystem::path(o.out) / "learner").string();
  lc.acknowledge_saved_only = !save_dir.empty();  // a killed learner loses no acknowledged episode
  fleet::FleetLearner<float> fleet(lc, learner);
  const bool resumed = !save_dir.empty() && std::filesystem::exists(std::filesystem::path(save_dir) / "manifest.json");
  if (resumed) {
    fleet.resume(save_dir);
    std::cerr << "[" << task.name << "] resumed " << save_dir << " at " << fleet.stats().env_steps << " env steps, "
              << fleet.stats().learner_steps << " learner steps\n";
  }
  std::cerr << "[" << task.name << "] learner on " << fleet.endpoint() << ", " << o.actors << " actor(s), " << steps
            << " env steps, at most " << o.ratio << " learner step(s) per env step\n";
  const auto start = Clock::now();
  Options actor_options = o;
  if (resumed) actor_options.demonstrations = 0;  // the saved demo buffer holds them
  const std::vector<pid_t> pids = spawn ? spawn_actors(actor_options, fleet.endpoint()) : std::vector<pid_t>{};
  PolicyRunner<float> runner(learner.model().encoder, learner.model().policy, learner.model().store);
  json curve = json::array();
  const auto evaluate_now = [&] {
    const EvalResult r = evaluate(*task.env, [&](const Observation& ob) { return runner.deterministic_action(ob); },
                                  o.eval_episodes, derive_seed(o.seed, seed_streams::evaluation, curve.size()));
    curve.push_back({fleet.stats().env_steps, r.success_rate()});
    return r.success_rate();
  };
  const auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  double eval_seconds = 0;
  long long next_eval = eval_interval, next_save = o.save_every;
  while (next_eval <= fleet.stats().env_steps) next_eval += eval_interval;
  while (next_save <= fleet.stats().env_steps) next_save += o.save_every;
  while (fleet.stats().env_steps < steps) {
    fleet.poll(0);
    if (!fleet.step()) fleet.poll(2);
    if (!save_dir.empty() && fleet.stats().env_steps >= next_save) {
      fleet.save(save_dir);
      while (next_save <= fleet.stats().env_steps) next_save += o.save_every;
    }
    if (fleet.stats().env_steps >= next_eval) {
      const auto t0 = Clock::now();
      const double success = evaluate_now();
      eval_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
      const fleet::LearnerStats& s = fleet.stats();
      std::cerr << std::fixed << std::setprecision(3) << "[" << task.name << "] step " << s.env_steps << "/" << steps << " episodes "
                << s.episodes << " learner steps " << s.learner_steps << " version " << s.version << " eval " << success
                << " | interventions " << s.interventions << " | actors " << fleet.live_actors() << " | " << std::setprecision(1)
                << seconds() << " s\n";
      while (next_eval <= s.env_steps) next_eval += eval_interval;
    }
  }
  const double train_seconds = seconds();
  if (!save_dir.empty()) fleet.save(save_dir);
  fleet.publish();
  fleet.broadcast_stop();
  const std::vector<int> exit_codes = examples::collect_actors(fleet, pids);
  const fleet::LearnerStats& s = fleet.stats();
  json report = {{"task", task.name},
                 {"suite", o.suite},
                 {"preset", o.preset},
                 {"seed", o.seed},
                 {"actors", o.actors},
                 {"env_steps", s.env_steps},
                 {"episodes", s.episodes},
                 {"learner_steps", s.learner_steps},
                 {"learner_steps_per_env_step", s.env_steps ? double(s.learner_steps) / double(s.env_steps) : 0.0},
                 {"wall_seconds", train_seconds},
                 {"evaluation_seconds", eval_seconds},
                 {"curve", curve},
                 {"final_success", curve.empty() ? -1.0 : curve.back()[1].get<double>()},
                 {"transport",
                  {{"messages", s.messages},
                   {"rejected", s.rejected},
                   {"demo_transitions", s.demo_transitions},
                   {"interventions", s.interventions},
                   {"dropped_episodes", s.dropped_episodes},
                   {"dropped_transitions", s.dropped_transitions},
                   {"versions_published", s.version},
                   {"param_sends", s.param_sends},
                   {"param_sends_dropped", s.param_sends_dropped}}},
                 {"actor_exit_codes", exit_codes}};
  std::cout << report.dump(2) << "\n";
  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    std::ofstream(std::filesystem::path(o.out) / "fleet_report.json") << report.dump(2) << "\n";
  }
  return 0;
}

void add_common(CLI::App* app, Options& o) {
  app->add_option("--suite", o.suite, "task suite: " + suite_names())->capture_default_str();
  app->add_option("--tasks", o.tasks, "size of the PointReach family")->capture_default_str();
  app->add_option("--task", o.task, "task index within the suite")->capture_default_str();
  app->add_option("--preset", o.preset, "paper | quick (the smaller networks and shorter stages of cider_continual's quick preset)")->capture_default_str();
  app->add_option("--seed", o.seed, "run seed (the actors' initial parameters equal the learner's)")->capture_default_str();
  app->add_option("--endpoint", o.endpoint, "ZeroMQ address (learner: bind; actor: connect)")->capture_default_str();
  app->add_option("--chunk", o.chunk, "transitions per message")->check(CLI::Range(1, 65536))->capture_default_str();
  app->add_option("--demonstrations", o.demonstrations, "operator demonstrations (recorded by actor 0)")->capture_default_str();
  app->add_option("--public-key", o.curve.public_key_file, "CurveZMQ: this process's public key file");
  app->add_option("--secret-key", o.curve.secret_key_file, "CurveZMQ: this process's secret key file");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cider_fleet: one task's RLPD run as a learner process and actor processes over ZeroMQ"};
  app.require_subcommand(1);
  Options o;
  CLI::App* run = app.add_subcommand("run", "learner here, --actors actor processes started on loopback");
  CLI::App* learner = app.add_subcommand("learner", "learner only (actors started separately)");
  CLI::App* actor = app.add_subcommand("actor", "one actor process");
  CLI::App* keygen = app.add_subcommand("keygen", "write a CurveZMQ key pair <out>/<name>.key and <name>.key_secret");
  for (CLI::App* a : {run, learner, actor}) add_common(a, o);
  for (CLI::App* a : {run, learner}) {
    a->add_option("--steps", o.steps, "online env steps to store (default: 30000, quick: the suite's quick budget)");
    a->add_option("--ratio", o.ratio, "at most this many learner steps per stored env step (0: no limit)")->capture_default_str();
    a->add_option("--publish-every", o.publish_every, "learner steps between parameter broadcasts")->capture_default_str();
    a->add_option("--eval-interval", o.eval_interval, "env steps between evaluations (default: a tenth of the budget)");
    a->add_option("--eval-episodes", o.eval_episodes, "episodes per evaluation")->capture_default_str();
    a->add_option("--out", o.out, "directory for fleet_report.json and the learner's saves (<out>/learner: a re-run resumes)");
    a->add_option("--authorized-keys", o.curve.authorized_keys_file, "CurveZMQ: file of the actors' public keys");
    a->add_option("--save-every", o.save_every, "env steps between saves into <out>/learner (episodes are acknowledged once saved)")
        ->check(CLI::Range(1LL, 1000000000LL))->capture_default_str();
  }
  run->add_option("--actors", o.actors, "actor processes")->check(CLI::Range(1, 64))->capture_default_str();
  actor->add_option("--id", o.id, "actor id (0 records the demonstrations)")->capture_default_str();
  actor->add_option("--lag", o.lag, "pace: wait while the learner owes more than this many learner steps (-1: off)");
  run->add_option("--lag", o.lag,
                  "actors wait while the learner owes more than this many learner steps to --ratio "
                  "(default: --publish-every when --ratio > 0, which keeps the ratio)");
  actor->add_option("--server-key", o.curve.server_public_key_file, "CurveZMQ: the learner's public key file");
  std::string key_dir = ".", key_name = "fleet";
  keygen->add_option("--out", key_dir)->capture_default_str();
  keygen->add_option("--name", key_name)->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    if (*keygen) {
      std::filesystem::create_directories(key_dir);
      const std::string base = (std::filesystem::path(key_dir) / key_name).string();
      fleet::write_curve_keypair(base + ".key", base + ".key_secret");
      std::cout << base << ".key\n" << base << ".key_secret\n";
      return 0;
    }
    if (*actor) return run_actor(o);
    if (*learner) o.actors = 0;
    if (*run && o.curve.enabled())
      throw std::invalid_argument("run starts its actors on loopback without CurveZMQ: use the learner and actor subcommands for keys");
    return run_learner(o, bool(*run));
  } catch (const std::exception& e) {
    std::cerr << "cider_fleet: " << e.what() << "\n";
    return 1;
  }
}
