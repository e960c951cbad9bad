// The continual protocol driver: one method over a task sequence, with a report and pictures.
//
//   cider_continual run --method cider --suite point_reach --seed 1 --out runs/cider-s1
//   cider_continual run --method experts --seed 1 --out runs/experts-s1
//   cider_continual run --method discorl --seed 1 --data runs/experts-s1 --out runs/discorl-s1
//   cider_continual summary runs/*/ --out runs/summary
//
// Methods built on the online loop (one row each in online_methods.hpp): cider, finetune, replay
// (Finetune+Replay), ewc (Finetune+EWC), experts (single-task learners from scratch, which also
// save every stage's transitions and policy). The offline methods bc, td3bc, sac_offline and discorl learn from an experts run's
// output (--data) and save each stage's policy to --out/policies/<kk>. Every hyper-parameter has
// the paper's value by default, but for what a suite sets apart (suites.hpp: on the Bullet suites
// a BC term) and what its preset does (presets.hpp: on the Bullet suites the early stop and the
// critic's entropy term; --preset quick shrinks networks and stages for short runs); --config FILE
// overrides any field (JSON, see --print-config). Progress
// goes to stderr (and with --tensorboard DIR, when built with cider::metrics, to a TensorBoard
// event file and metrics.jsonl under DIR/<label or method>-s<seed>); after every stage of an online method the learner, archives and progress are
// saved under --out, and re-running the same command resumes after the last completed stage
// (offline runs start over). With --actors N (online methods) every stage's episodes come from N
// actor processes (this binary again) over ZeroMQ on loopback, while this process stores them,
// learns, distils and evaluates (cider::fleet, docs/fleet.md).
#include "cider/baselines/offline_report.hpp"
#include "cider/continual/continual_loop.hpp"
#include "cider/continual/continual_report.hpp"
#include "cider/tools/report_figures.hpp"
#include "offline_runs.hpp"
#include "online_methods.hpp"
#include "suites.hpp"

#ifdef CIDER_HAVE_FLEET
#include "actor_process.hpp"
#endif
#ifdef CIDER_HAVE_METRICS
#include "cider_metrics/metrics_sink.hpp"
#endif

#include <CLI/CLI.hpp>

#include <iomanip>
#include <iostream>

namespace {

using namespace cider;


void print_matrix(const RunReport& r) {
  const int n = int(r.task_names.size());
  std::cout << "\nSuccess matrix S[task][stage] (%, mean over " << r.success.protocol().sets << " sets of "
            << r.success.protocol().episodes_per_set << " episodes):\n" << std::setw(24) << "task \\ after stage";
  for (int k = 0; k < n; ++k) std::cout << std::setw(7) << k + 1;
  std::cout << "\n";
  for (int i = 0; i < n; ++i) {
    std::cout << std::setw(24) << r.task_names[std::size_t(i)].substr(0, 23);
    for (int k = 0; k < n; ++k) {
      if (i > k || k >= r.success.completed_stages()) std::cout << std::setw(7) << "";
      else std::cout << std::setw(7) << std::fixed << std::setprecision(0) << 100 * r.success.mean(i, k);
    }
    std::cout << "\n";
  }
  std::cout << std::setw(24) << "A_k";
  for (int k = 0; k < r.success.completed_stages(); ++k) std::cout << std::setw(7) << std::fixed << std::setprecision(0) << 100 * r.success.stage_average(k);
  std::cout << "\n";
  bool any_drift = false;
  for (const StageRecord& s : r.stages) any_drift = any_drift || !s.teacher_kl.empty();
  if (!any_drift) return;
  std::cout << "\nDrift on each task's archive, KL(policy || teacher) in nats at the end of each later stage:\n"
            << std::setw(24) << "task \\ after stage";
  for (int k = 0; k < n; ++k) std::cout << std::setw(7) << k + 1;
  std::cout << "\n";
  for (int i = 0; i + 1 < n; ++i) {  // the last task has no later stage
    std::cout << std::setw(24) << r.task_names[std::size_t(i)].substr(0, 23);
    for (int k = 0; k < n && k < int(r.stages.size()); ++k) {
      const std::vector<double>& kl = r.stages[std::size_t(k)].teacher_kl;
      if (k <= i || std::size_t(i) >= kl.size()) std::cout << std::setw(7) << "";
      else std::cout << std::setw(7) << std::fixed << std::setprecision(2) << kl[std::size_t(i)];
    }
    std::cout << "\n";
  }
}

std::vector<std::string> task_names(const Suite& suite) {
  std::vector<std::string> names;
  for (const ContinualTask& t : suite.tasks()) names.push_back(t.name);
  return names;
}

// How an online run's episodes are made: in this process (actors = 0), or by `actors` actor
// processes started per stage with this run's own arguments plus the --actor-* ones.
struct ActingOptions {
  int actors = 0;
  long long lead = 100;  // pacing: actors act at most this many learner steps ahead of the learner
  std::vector<std::string> run_args;  // the arguments after `run`
  // actor mode (set by the learner for the processes it starts)
  std::string actor_endpoint;
  std::uint32_t actor_id = 0;
  int actor_stage = 0;
  std::uint64_t actor_seed = 0;
};
constexpr long long kPublishEvery = 10;  // learner steps between parameter broadcasts
constexpr int kChunk = 50;               // transitions per message

#ifdef CIDER_HAVE_FLEET
// One stage's actor processes, restarted when one dies mid-stage.
struct StageActors {
  std::vector<pid_t> pids;
  std::vector<std::vector<std::string>> args;
  int restarts = 0;
};

void serve_stages_from_actors(ContinualLoop<float>& runner, const ActingOptions& acting, ProgressSink& progress) {
  runner.set_episode_sources([&acting, &progress](std::size_t stage, OnlineTrainer<float>& trainer) {
    fleet::LearnerConfig lc;
    lc.endpoint = "tcp://127.0.0.1:*";
    lc.publish_every = kPublishEvery;
    lc.actor_timeout_ms = 60000;  // a child's death is seen by waitpid; evaluations pause the polling
    auto actors = std::make_shared<StageActors>();
    fleet::FleetActorHooks<float> hooks;
    hooks.start = [actors, &acting, stage, seed = trainer.seed()](const std::string& endpoint) {
      for (int i = 0; i < acting.actors; ++i) {
        std::vector<std::string> a = acting.run_args;
        a.insert(a.begin(), "run");
        for (const std::string& x : {std::string("--actor-endpoint"), endpoint, std::string("--actor-id"), std::to_string(i),
                                     std::string("--actor-stage"), std::to_string(stage), std::string("--actor-seed"), std::to_string(seed)})
          a.push_back(x);
        actors->args.push_back(a);
        actors->pids.push_back(examples::spawn_self(a));
      }
    };
    hooks.supervise = [actors, &progress] {
      for (std::size_t i = 0; i < actors->pids.size(); ++i) {
        int status = 0;
        if (::waitpid(actors->pids[i], &status, WNOHANG) != actors->pids[i]) continue;
        if (++actors->restarts > 10) throw std::runtime_error("fleet: actor processes keep ending mid-stage (10 restarts)");
        progress.note("", "fleet: actor " + std::to_string(i) + " ended mid-stage (status " + std::to_string(status) + "): restarted");
        actors->pids[i] = examples::spawn_self(actors->args[i]);
      }
    };
    hooks.stop = [actors, &progress](fleet::FleetLearner<float>& f) {
      const std::vector<int> codes = examples::collect_actors(f, actors->pids);
      const fleet::LearnerStats& s = f.stats();
      std::string exits;
      for (int c : codes) exits += (exits.empty() ? "" : ",") + std::to_string(c);
      progress.note("", "fleet: " + std::to_string(s.episodes) + " episodes from " + std::to_string(codes.size()) + " actors, " +
                            std::to_string(s.version) + " versions, " +
                            std::to_string(s.rejected) + " rejected, " + std::to_string(s.dropped_episodes) + " dropped, " +
                            std::to_string(actors->restarts) + " restarts, actor exits " + exits);
    };
    return std::make_unique<fleet::FleetEpisodes<float>>(lc, trainer, hooks);
  });
}

// An actor process of stage `acting.actor_stage`: the stage's task with its operator attached.
int run_stage_actor(const Suite& suite, const RunConfig& cfg, const ActingOptions& acting) {
  const std::vector<ContinualTask> tasks = suite.tasks();
  if (acting.actor_stage < 0 || acting.actor_stage >= int(tasks.size()))
    throw std::invalid_argument("--actor-stage: expected 0.." + std::to_string(tasks.size() - 1) + ", found " + std::to_string(acting.actor_stage));
  const ContinualTask& task = tasks[std::size_t(acting.actor_stage)];
  fleet::ActorConfig ac;
  ac.endpoint = acting.actor_endpoint;
  ac.actor_id = acting.actor_id;
  ac.chunk = kChunk;
  ac.max_backlog = acting.lead;
  fleet::FleetActor<float> actor(ac, task.env->observation_spec(), task.env->action_dim(), cfg.loop.rlpd.model, acting.actor_seed);
  examples::ActorLoop loop;
  loop.name = "actor " + std::to_string(acting.actor_id) + ", " + task.name;
  loop.wait_for_parameters = true;
  loop.seed = acting.actor_seed;
  loop.actor_id = acting.actor_id;
  return examples::run_actor_loop(actor, *task.env, task.op, loop);
}
#endif

// An online method's run, resumed after the last completed stage saved under `out`.
// `metrics` (null: none) receives the progress beside stderr (--tensorboard).
RunReport run_online(const OnlineMethod& method, const Suite& suite, const RunConfig& cfg, const BaselineOptions& o,
                     const json& config, std::uint64_t seed, const std::string& out, const ActingOptions& acting,
                     ProgressSink* metrics) {
  MethodRun run = method.build(cfg, o);
  StreamProgress stream(std::cerr);
  ProgressTee progress({&stream, metrics});
  ContinualLoop<float> runner(suite.tasks(), std::move(run.method), cfg.loop, seed, out, &progress);
  runner.set_hooks(std::move(run.hooks));
#ifdef CIDER_HAVE_FLEET
  if (acting.actors > 0) serve_stages_from_actors(runner, acting, progress);
#else
  if (acting.actors > 0) throw std::invalid_argument("--actors: this build has no fleet layer (cider::fleet needs libzmq3-dev and cppzmq-dev)");
#endif
  return make_run_report(method.name, config, seed, task_names(suite), runner.run(), cfg.loop.eval_sets, cfg.loop.eval_episodes,
                         double(cfg.loop.trainer.max_env_steps));
}

// An offline method's run on the data of the experts run in `data`; also writes offline_stages.json
// and each stage's policy to out/policies/<kk>.
RunReport run_offline_method(const std::string& method, const Suite& suite, const RunConfig& cfg, const BaselineOptions& o,
                             const json& config, std::uint64_t seed, const std::string& out, const std::string& data,
                             ProgressSink* metrics) {
  if (data.empty())
    throw std::invalid_argument("--method " + method + " learns from recorded data: give --data, the --out directory of a " +
                                "`cider_continual run --method experts` with the same --suite, --tasks, --order and --seed");
  if (std::filesystem::exists(out) && std::filesystem::exists(data) && std::filesystem::equivalent(out, data))
    throw std::invalid_argument("--out must differ from --data (the experts run's report would be overwritten)");
  check_expert_run(data, config, seed, method == "discorl");
  const ExpertRunData<float> d = load_expert_run<float>(data, task_names(suite), method == "discorl");
  StreamProgress stream(std::cerr);
  ProgressTee progress({&stream, metrics});
  const std::vector<OfflineStageResult> stages = run_offline(method, suite.tasks(), cfg, o, d, seed, &progress, std::filesystem::path(out) / "policies");
  std::filesystem::create_directories(out);
  write_json_file(std::filesystem::path(out) / "offline_stages.json", offline_stages_json(stages));
  return make_run_report(method, config, seed, task_names(suite), stages, cfg.loop.eval_sets, cfg.loop.eval_episodes);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cider: continual learning over a task sequence (CIDER and baselines)"};
  app.require_subcommand(1);

  CLI::App* run = app.add_subcommand("run", "run one method over a task sequence");
  std::string method = "cider", suite_name = "point_reach", preset = "paper", config_file, out, order, routing, loss, sampling, data;
  std::uint64_t seed = 1;
  int num_tasks = 3, scratch_stage = -1;
  double ratio = -1, clearance_mm = -1;
  long long budget = 0;
  bool print_config = false;
  run->add_option("--method", method,
                  "online: cider | finetune | replay | ewc | experts; offline, from an experts run's --out given as --data: "
                  "bc | td3bc | sac_offline | discorl")
      ->capture_default_str();
  run->add_option("--suite", suite_name, "task suite: " + suite_names())->capture_default_str();
  run->add_option("--tasks", num_tasks, "number of tasks (point_reach only)")->check(CLI::PositiveNumber)->capture_default_str();
  run->add_option("--clearance-mm", clearance_mm,
                  "Bullet suites: extra per-side clearance added to every fit, mm (default " +
                      std::to_string(kDefaultExtraClearanceMm).substr(0, 3) + "; 0 = the tight fits of docs/tasks.md)")
      ->check(CLI::Range(0.0, 10.0));
  run->add_option("--order", order, "task order as comma-separated indices, e.g. 2,0,1; a subset runs only those tasks (default: all, suite order)");
  run->add_option("--seed", seed, "run seed")->capture_default_str();
  run->add_option("--preset", preset, "paper (the paper's settings but for the suite's departures, docs/design.md) | quick (smaller networks, shorter stages: the main job)")->capture_default_str();
  run->add_option("--config", config_file, "JSON file overriding any configuration field");
  run->add_option("--steps", budget, "budget per stage (overrides the preset): env steps, or gradient steps for the offline methods")
      ->check(CLI::PositiveNumber);
  run->add_option("--data", data,
                  "offline methods: the --out directory of a `run --method experts` on the same suite, tasks, order and seed");
  run->add_option("--routing", routing, "ablation: adapter gradient routing default | both | frozen");
  run->add_option("--scratch-stage", scratch_stage, "ablation: stage (1-based) initialised from scratch instead of continuing");
  run->add_option("--ratio", ratio, "ablation: distillation updates per RL update (u_ID / u_RL)")->check(CLI::NonNegativeNumber);
  run->add_option("--sampling", sampling, "ablation: balanced | proportional");
  run->add_option("--loss", loss, "ablation: reverse_kl | forward_kl | nll | mse");
  std::string label;
  run->add_option("--label", label, "how summaries and pictures name this run (default: the method), e.g. for an ablation");
  run->add_option("--out", out, "run directory (default runs/<method>-<suite>-s<seed>)");
  std::string tensorboard;
#ifdef CIDER_HAVE_METRICS
  run->add_option("--tensorboard", tensorboard,
                  "also write live metrics to DIR/<label or method>-s<seed>/: a TensorBoard event file and metrics.jsonl "
                  "(tags in docs/user-guide.md); a resumed run continues them");
#endif
  int threads = 1;
  run->add_option("--threads", threads,
                  "the learner's threads (0: one per core); the results are the same bits on every count, only the wall time "
                  "changes (on the project machine 2 threads gain ~10% with 256-wide networks and nothing below: "
                  "docs/performance.md)")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
  run->add_flag("--print-config", print_config, "print the full configuration as JSON and exit");
  ActingOptions acting;
  run->add_option("--actors", acting.actors,
                  "online methods: each stage's episodes from this many actor processes over ZeroMQ on loopback (0: in this process)")
      ->check(CLI::Range(0, 64))
      ->capture_default_str();
  run->add_option("--actor-lead", acting.lead,
                  "with --actors: an actor acts at most this many learner steps ahead of the learner (the learner makes "
                  "trainer.learner_steps_per_env_step per env step all the same)")
      ->check(CLI::Range(0LL, 1000000LL))
      ->capture_default_str();
  // set by the learner for the actor processes it starts
  run->add_option("--actor-endpoint", acting.actor_endpoint)->group("");
  run->add_option("--actor-id", acting.actor_id)->group("");
  run->add_option("--actor-stage", acting.actor_stage)->group("");
  run->add_option("--actor-seed", acting.actor_seed)->group("");

  CLI::App* summary = app.add_subcommand("summary", "collect several runs' reports into one table and figure");
  std::vector<std::string> inputs;
  std::string summary_out = "runs/summary";
  summary->add_option("reports", inputs, "run directories or report.json files")->required();
  summary->add_option("--out", summary_out, "output directory")->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  try {
    if (*summary) {
      std::vector<RunReport> reports;
      for (const std::string& in : inputs) reports.push_back(read_report(in));
      const json table = summarize(reports);
      write_summary(table, summary_out);
      std::cout << summary_markdown(table) << "\nwritten: " << summary_out << "/summary.{md,json,svg}\n";
      return 0;
    }

    json file_config = config_file.empty() ? json::object() : read_json_file(config_file);
    json operator_section;
    if (file_config.contains("operator")) {
      operator_section = file_config["operator"];
      file_config.erase("operator");
    }
    Suite suite = make_suite(suite_name, num_tasks, order, clearance_mm, operator_section, config_file + ": config.operator");
    const OnlineMethod* online = find_online_method(method);
    const bool offline = is_offline_method(method);
    if (!online && !offline)
      throw std::invalid_argument("unknown method '" + method + "' (" + online_method_names() +
                                  "; offline from an experts run: bc, td3bc, sac_offline, discorl)");
    RunConfig cfg;
    cfg.loop.rlpd.target_entropy = suite.info.target_entropy;
    cfg.loop.rlpd.bc_weight = suite.info.bc_weight;
    cfg = with_preset(cfg, suite.info.presets(preset));
    cfg.loop.rlpd.threads = threads;  // before --config, which may set rlpd.threads too
    BaselineOptions baselines;
    if (preset == "quick") baselines = quick_baseline_options();
    if (online) online->configure(cfg, baselines);
    if (!config_file.empty()) {
      baselines = take_baseline_options(file_config, baselines, config_file);
      cfg = run_config_from_json(file_config, cfg, config_file);
    }
    if (budget > 0) (offline ? offline_steps(method, baselines) : cfg.loop.trainer.max_env_steps) = budget;
    if (!routing.empty()) cfg.loop.rlpd.routing = GradientRouter::preset(routing);
    if (scratch_stage > 0) cfg.loop.scratch_stage = scratch_stage - 1;
    if (ratio >= 0) cfg.distillation.ratio = ratio;
    if (!sampling.empty()) cfg.distillation.sampling = task_sampling_from_string(sampling);
    if (!loss.empty()) cfg.distillation.loss = distill_loss_from_string(loss);
    cfg.validate();
    baselines.validate();
    if (!offline && !data.empty()) throw std::invalid_argument("--data is for the offline methods (bc, td3bc, sac_offline, discorl) only");
    json config = to_json(cfg);
    if (online) config.update(online->recorded_options(baselines));
    if (offline) config["offline"] = offline_json(baselines);
    if (!suite.info.operator_settings.is_null()) config["operator"] = suite.info.operator_settings;
    if (print_config) {
      std::cout << config.dump(2) << "\n";
      return 0;
    }
    if (!acting.actor_endpoint.empty()) {
#ifdef CIDER_HAVE_FLEET
      return run_stage_actor(suite, cfg, acting);
#else
      throw std::invalid_argument("--actor-endpoint: this build has no fleet layer");
#endif
    }
    if (acting.actors > 0 && offline) throw std::invalid_argument("--actors is for the online methods (the offline ones do not act)");
    if (acting.actors > 0) config["fleet_actors"] = acting.actors;
    for (int i = 1, after_run = 0; i < argc; ++i) {  // this run's arguments, for its actor processes
      if (after_run) acting.run_args.push_back(argv[i]);
      after_run = after_run || std::string(argv[i]) == "run";
    }
    config["suite"] = suite_name;
    config["suite_tasks"] = suite.envs.size();
    config["order"] = suite.order;
    config["extra_clearance_mm"] = suite.info.extra_clearance_mm;
    if (offline) config["data"] = data;
    if (out.empty()) out = "runs/" + method + "-" + suite_name + "-s" + std::to_string(seed);

    std::unique_ptr<ProgressSink> metrics_sink;
#ifdef CIDER_HAVE_METRICS
    if (!tensorboard.empty()) {
      auto sink = std::make_unique<metrics::MetricsSink>(metrics::run_folder(tensorboard, label.empty() ? method : label, seed));
      std::cerr << "metrics: " << sink->folder().string() << "\n";
      metrics_sink = std::move(sink);
    }
#endif
    RunReport report = offline ? run_offline_method(method, suite, cfg, baselines, config, seed, out, data, metrics_sink.get())
                               : run_online(*online, suite, cfg, baselines, config, seed, out, acting, metrics_sink.get());
    report.label = label;
    write_report(report, out);
    print_matrix(report);
    double wall = 0;
    for (const StageRecord& s : report.stages) wall += s.wall_time_s;
    std::cout << "final average " << std::fixed << std::setprecision(1)
              << 100 * report.success.stage_average(int(report.task_names.size()) - 1) << "%, wall time " << wall
              << " s\nreport and pictures: " << out << "/{report.json, success_matrix.svg, stage_average.svg, learning_curves.svg, retention.svg"
              << (offline ? ", offline_stages.json" : "") << "}\n";
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
