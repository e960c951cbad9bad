// What a trained policy does on one Bullet task, episode by episode, with no operator: whether
// it succeeds, and if not, where the held object ends up relative to the seated goal (remaining
// distance along the axis, lateral offset, rotation), the phase the scripted controller would be
// in there (align / approach: never reached the entrance; retreat: jammed, misaligned inside the
// entrance; insert: aligned but not pushed home), how close it came, and the largest contact force.
//
//   cider_inspect_policy --run runs/experts-s1 --stage 2 [--episodes 20] [--seed 7] [--trace 0]
//
// --run is a `cider_continual run` directory of the Bullet suite (its report.json gives the
// networks, the task order and the clearance). The policy is experts/<stage> for an experts run,
// or --snapshot DIR (any policy snapshot). --trace K prints every step of episode K.
// --learner DIR (a learner checkpoint, e.g. a continual run's learner/: the policy after its last
// completed stage) loads every group, the critics too: the trace then shows min_e Q(s, policy
// action) against min_e Q(s, operator action), and a last line sets their means over every step
// of every episode beside the mean discounted return that followed each step: critics that rate
// a failing policy's actions high, and above the operator's, are wrong where the policy goes.
// Without --snapshot the policy is the checkpoint's.
// --noise-scale X multiplies the perception noise (0: exact poses), to see how much of a
// failure the policy's noisy view of the fixture explains. --stochastic samples the actions as the
// training episodes do (the operator still detached), to tell a failure of the mean from one of
// the policy.

#include "cider_bullet/scripted_operator.hpp"
#include "cider_bullet/tasks.hpp"

#include <cider/baselines/offline.hpp>
#include <cider/algo/config_json.hpp>
#include <cider/data/model_checkpoint.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

using namespace cider_bullet;

namespace {

const char* kUsage =
    "usage: cider_inspect_policy --run DIR [--stage K] [--snapshot DIR] [--learner DIR] [--episodes N] [--seed S]\n"
    "                            [--trace E] [--noise-scale X] [--stochastic]\n"
    "  --run DIR          a `cider_continual run --suite bullet` directory (networks, task order, clearance)\n"
    "  --stage K          the task of stage K (0-based); the policy is DIR/experts/<K> unless --snapshot or --learner\n"
    "  --snapshot DIR     another policy snapshot of the same networks\n"
    "  --learner DIR      a learner checkpoint (e.g. DIR/learner: the policy after the last completed stage);\n"
    "                     its policy unless --snapshot, and its critics' min-Q of the policy's and the\n"
    "                     operator's action along the traced episode and on average over all of them\n"
    "  --episodes N       episodes to replay (default 20), from --seed S (default 7)\n"
    "  --trace E          print every step of episode E\n"
    "  --noise-scale X    multiply the perception noise (0: exact poses)\n"
    "  --stochastic       sample the policy's actions (as in training, without the operator) instead of its mean\n";

struct Options {
  std::string run, snapshot, learner;
  int stage = 0, episodes = 20, trace = -1;
  double noise_scale = 1;
  bool stochastic = false;
  std::uint64_t seed = 7;
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      std::exit(0);
    }
    if (a == "--run") o.run = next();
    else if (a == "--snapshot") o.snapshot = next();
    else if (a == "--learner") o.learner = next();
    else if (a == "--stage") o.stage = std::stoi(next());
    else if (a == "--episodes") o.episodes = std::stoi(next());
    else if (a == "--seed") o.seed = std::stoull(next());
    else if (a == "--trace") o.trace = std::stoi(next());
    else if (a == "--noise-scale") o.noise_scale = std::stod(next());
    else if (a == "--stochastic") o.stochastic = true;
    else throw std::invalid_argument("unknown argument '" + a + "'");
  }
  if (o.run.empty()) throw std::invalid_argument("--run is required");
  if (o.episodes < 1) throw std::invalid_argument("--episodes must be positive");
  return o;
}

void print_error(const TaskEnv& env) {
  const GoalError e = env.goal_error();
  const double twist = e.rotation.dot(env.insertion_axis());  // about the insertion axis
  const double tilt = (e.rotation - twist * env.insertion_axis()).norm();
  std::printf("along %6.2f mm  lateral %5.2f mm  rotation %6.4f rad (tilt %6.4f, twist %+7.4f)  phase %-8s", 1e3 * e.along,
              1e3 * e.lateral.norm(), e.rotation.norm(), tilt, twist, phase_name(scripted_phase(env)));
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    const std::filesystem::path run(o.run);
    const cider::json report = cider::read_json_file(run / "report.json");
    const cider::json& config = report.at("config");
    if (config.value("suite", std::string()) != "bullet")
      throw std::invalid_argument(o.run + " is not a run of the bullet (perception) suite");
    const auto order = config.at("order").get<std::vector<int>>();
    if (o.stage < 0 || o.stage >= int(order.size())) throw std::invalid_argument("--stage out of range");
    Fit fit;
    fit.extra_clearance = config.at("extra_clearance_mm").get<double>() * 1e-3;
    TaskEnvConfig env_config;
    env_config.perception_position_noise *= o.noise_scale;
    env_config.perception_rotation_noise *= o.noise_scale;
    TaskEnv env(all_tasks(fit)[std::size_t(order[std::size_t(o.stage)])], env_config);

    cider::ActorCriticConfig model;
    cider::read_config(config.at("rlpd").at("model"), "config.rlpd.model", model);
    cider::ActorCritic<float> ac(env.observation_spec(), env.action_dim(), model, 0);
    // the policy: --snapshot, else the learner checkpoint alone if given, else the experts run's snapshot
    const bool from_learner = o.snapshot.empty() && !o.learner.empty();
    const std::filesystem::path snap = from_learner ? std::filesystem::path(o.learner)
                                       : o.snapshot.empty() ? cider::expert_snapshot_dir(run, std::size_t(o.stage))
                                                            : std::filesystem::path(o.snapshot);
    if (!from_learner) cider::load_policy(ac, cider::load_policy_snapshot<float>(snap), snap.string());
    if (!o.learner.empty()) {
      const cider::CheckpointReader reader(o.learner);
      cider::CheckpointRestore restore(reader);
      stage_params(restore, ac.store);
      restore.commit();
    }
    cider::PolicyRunner<float> runner(ac.encoder, ac.policy, ac.store);
    cider::Tape<float> q_tape;
    auto q_value = [&](const cider::Observation& obs, const cider::Vector& a) {
      q_tape.reset();
      cider::Matrix<float> state = obs.state, action = a;
      const auto z = ac.encoder.forward(q_tape, ac.store, q_tape.view(state.data(), state.rows(), 1));
      return double(cider::colwise_min(ac.critic.forward(q_tape, ac.store, z, q_tape.view(action.data(), action.rows(), 1))).value()(0, 0));
    };

    const double gamma = config.at("rlpd").at("gamma").get<double>();
    double q_policy_sum = 0, q_operator_sum = 0, return_sum = 0;
    long long q_steps = 0;

    std::cout << env.name() << ", policy " << snap.string() << ", " << o.episodes << " episodes from seed " << o.seed << "\n";
    int successes = 0;
    for (int k = 0; k < o.episodes; ++k) {
      cider::Observation obs = env.reset(cider::derive_seed(o.seed, cider::seed_streams::inspection, std::uint64_t(k)));
      runner.seed(cider::derive_seed(o.seed, cider::seed_streams::policy, std::uint64_t(k)));
      double closest = goal_distance(env), max_force = 0;
      bool success = false;
      int steps = 0;
      for (bool done = false; !done; ++steps) {
        const cider::Vector a = runner.act(obs, !o.stochastic).cast<float>();
        double q_policy = 0, q_operator = 0;
        if (!o.learner.empty()) {
          q_policy = q_value(obs, a);
          q_operator = q_value(obs, scripted_action(env));
          q_policy_sum += q_policy;
          q_operator_sum += q_operator;
          ++q_steps;
        }
        const cider::StepResult s = env.step(a);
        success = s.success;
        done = s.terminated || s.truncated;
        obs = s.observation;
        closest = std::min(closest, goal_distance(env));
        max_force = std::max(max_force, s.info.at("contact_force_N"));
        if (k == o.trace) {
          std::printf("  step %3d  ", steps);
          print_error(env);
          std::printf("  force %5.2f N", s.info.at("contact_force_N"));
          if (!o.learner.empty()) std::printf("  Q policy %.3f operator %.3f", q_policy, q_operator);
          std::printf("  action");
          for (int i = 0; i < 6; ++i) std::printf(" %+.2f", a[i]);
          std::printf("\n");
        }
      }
      successes += success;
      // the only reward is 1 on the step that succeeds: gamma^(steps after this one) if it came
      if (success) return_sum += gamma < 1 ? (1 - std::pow(gamma, steps)) / (1 - gamma) : double(steps);
      std::printf("episode %2d  %-7s %3d steps  end: ", k, success ? "success" : "fail", steps);
      print_error(env);
      std::printf("  closest %5.2f mm  max force %5.2f N\n", 1e3 * closest, max_force);
    }
    std::printf("success %d / %d\n", successes, o.episodes);
    if (q_steps > 0)
      std::printf("critics over all %lld steps (means): min-Q of the policy's action %.3f, of the operator's %.3f; "
                  "discounted return that followed %.3f\n",
                  q_steps, q_policy_sum / double(q_steps), q_operator_sum / double(q_steps), return_sum / double(q_steps));
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n" << kUsage;
    return 1;
  }
  return 0;
}
