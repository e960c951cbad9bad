#pragma once
// The actor side of the example drivers (cider_fleet, cider_continual --actors): one actor
// process's loop over a task, and starting such processes from the learner on loopback.
#include "cider/fleet/fleet.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

namespace cider::examples {

struct ActorLoop {
  std::string name;               // for the closing line, e.g. "actor 1"
  int demonstrations = 0;         // the operator's, recorded first (seeds as OnlineTrainer's)
  bool wait_for_parameters = false;  // act only with the learner's parameters (a continual stage's policy is not the initial one)
  std::uint64_t seed = 1;         // demonstration and episode seeds
  std::uint32_t actor_id = 0;     // each actor's episodes draw from their own seed range
};

// Runs the operator's demonstrations, then episodes of the policy with the operator attached,
// until the learner says stop (returns 0) or has been silent for a minute (returns 3).
inline int run_actor_loop(fleet::FleetActor<float>& actor, Env& env, Operator* op, const ActorLoop& loop) {
  using Clock = std::chrono::steady_clock;
  auto last_contact = Clock::now();
  long long heard = 0;
  // false once the run is over, or the learner has been silent for a minute (this process gives up)
  const auto alive = [&] {
    actor.poll();
    const long long now_heard = actor.stats().acks + actor.stats().params_applied;
    if (now_heard != heard) {
      heard = now_heard;
      last_contact = Clock::now();
    }
    return !actor.stop_requested() && Clock::now() - last_contact < std::chrono::seconds(60);
  };
  while ((!actor.connected() || (loop.wait_for_parameters && actor.stats().params_applied == 0)) && alive()) {
    if (actor.stats().rejections > 0) throw std::runtime_error(loop.name + ": " + actor.stats().last_error);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  if (loop.demonstrations > 0 && !op) throw std::invalid_argument(loop.name + ": demonstrations need an operator");
  env.set_operator(nullptr);
  for (int d = 0; d < loop.demonstrations && alive(); ++d) {  // as OnlineTrainer::collect_demonstrations
    const std::uint64_t s = derive_seed(loop.seed, seed_streams::demonstration, std::uint64_t(d));
    Observation obs = env.reset(s);
    op->on_reset(obs, s);
    for (bool done = false; !done;) {
      const std::optional<Vector> a = op->demonstrate(obs);
      if (!a) throw std::invalid_argument(loop.name + ": the operator cannot demonstrate");
      const StepResult r = env.step(*a);
      actor.record(obs, r, true);
      done = r.terminated || r.truncated;
      obs = r.observation;
    }
  }
  env.set_operator(op);
  const std::uint64_t first_episode = 1000003ULL * (loop.actor_id + 1);
  for (std::uint64_t e = first_episode; alive(); ++e) {
    actor.seed_policy(derive_seed(loop.seed, seed_streams::policy, e));
    Observation obs = env.reset(derive_seed(loop.seed, seed_streams::training, e));
    for (bool done = false; !done;) {
      actor.poll();
      actor.pace();
      const StepResult r = env.step(actor.act(obs, false).cast<float>());
      actor.record(obs, r);
      done = r.terminated || r.truncated;
      obs = r.observation;
    }
  }
  const fleet::ActorStats& s = actor.stats();
  std::cerr << "[" << loop.name << "] episodes " << s.episodes_recorded << ", parameters applied " << s.params_applied
            << " (last version " << actor.param_version() << "), send failures " << s.send_failures << ", resent episodes "
            << s.episodes_resent << (actor.stop_requested() ? "" : ", gave up: no learner for 60 s") << "\n";
  return actor.stop_requested() ? 0 : 3;
}

// Starts this binary again with `args` (args[0] is the first argument after the program name) as
// a child process that ends with this one (PR_SET_PDEATHSIG), so a killed learner leaves no
// stray actor behind.
inline pid_t spawn_self(std::vector<std::string> args) {
  // Everything that allocates happens before the fork: the learner has threads (ZeroMQ's), and the
  // child of a threaded process may only make async-signal-safe calls until it execs.
  args.insert(args.begin(), "/proc/self/exe");
  std::vector<char*> cargs;
  for (std::string& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(0);  // the learner died before prctl
    ::execv("/proc/self/exe", cargs.data());
    static const char failed[] = "execv of /proc/self/exe failed\n";
    if (::write(2, failed, sizeof failed - 1) < 0) ::_exit(127);
    ::_exit(127);
  }
  return pid;
}

// After broadcast_stop: waits up to 10 s for the actors to exit, polling the learner so that the
// stop reaches them (and repeating it); kills those still running. Returns the exit codes (-1:
// killed or crashed).
inline std::vector<int> collect_actors(fleet::FleetLearner<float>& fleet, const std::vector<pid_t>& pids) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  std::vector<int> exit_codes;
  for (pid_t pid : pids) {
    int status = 0;
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      fleet.poll(5);
      if (std::chrono::steady_clock::now() > until) {
        ::kill(pid, SIGTERM);
        ::waitpid(pid, &status, 0);
        break;
      }
      fleet.broadcast_stop();
    }
    exit_codes.push_back(WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  }
  return exit_codes;
}

}  // namespace cider::examples
