// Loopback throughput and parameter-broadcast latency of cider::fleet (issue 14).
//
//   cider_fleet_bench --actors 2 --obs perception --seconds 5
//
// One learner (this process) and --actors actor processes (forked). Phase 1: every actor sends
// synthetic 200-step episodes (chunks of --chunk transitions) as fast as it can for --seconds; the
// learner decodes, stages and stores them in its replay buffers (no learner steps), and the rate is
// the number of transitions stored per second. Phase 2: the learner publishes --updates parameter
// versions of the paper-sized network (256-wide), --gap-ms apart; each actor polls and records the
// time from the learner's send to its apply (decode, hash check, copy), on the machine's one steady
// clock. Everything runs on the cores this process may use (pin it with taskset).
//
// Observations: perception = 48 floats; depth = 1x64x64 uint8 image + 24 floats of proprio.
#include "cider/fleet/fleet.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <thread>

using namespace cider;
using namespace cider::fleet;
using Clock = std::chrono::steady_clock;

namespace {

struct Options {
  int actors = 1;
  std::string obs = "perception";
  double seconds = 5;
  int updates = 50;
  int gap_ms = 20;
  int chunk = 50;
};

ObservationSpec spec_of(const std::string& obs) {
  if (obs == "perception") return ObservationSpec{48, {}};
  if (obs == "depth") return ObservationSpec{24, {CameraSpec{"wrist_depth", 1, 64, 64}}};
  throw std::invalid_argument("--obs: expected perception or depth, found '" + obs + "'");
}

// The actor process: episodes until the first parameter version > 0 arrives, then latencies.
[[noreturn]] void actor_main(const Options& o, const std::string& endpoint, std::uint32_t id, int fd) {
  int code = 0;
  try {
    const ObservationSpec spec = spec_of(o.obs);
    ActorConfig ac;
    ac.endpoint = endpoint;
    ac.actor_id = id;
    ac.chunk = std::uint32_t(o.chunk);
    FleetActor<float> actor(ac, spec, 6, ActorCriticConfig{}, 1);
    while (!actor.connected()) actor.poll_wait(5);
    Observation obs;
    obs.state = Vector::Constant(spec.state_dim, 0.1f);
    for (const CameraSpec& c : spec.cameras) obs.images.emplace_back(std::size_t(c.pixels()), std::uint8_t(7));
    StepResult s;
    s.observation = obs;
    s.action = Vector::Constant(6, 0.2f);
    std::vector<std::uint64_t> latency;
    for (int step = 0; !actor.stop_requested(); ++step) {
      if (actor.param_version() == 0) {
        s.truncated = (step % 200) == 199;
        actor.record(obs, s);
        if (step % 10 == 0) actor.poll();
      } else {
        const std::uint64_t before = actor.param_version();
        if (actor.poll_wait(1) && actor.param_version() > 1 && actor.param_version() != before)
          latency.push_back(actor.stats().last_param_latency_ns);
      }
    }
    // one write (count, then values), atomic while under PIPE_BUF, so the actors' reports do not interleave
    latency.resize(std::min<std::size_t>(latency.size(), 400));
    latency.insert(latency.begin(), latency.size());
    if (::write(fd, latency.data(), 8 * latency.size()) != ssize_t(8 * latency.size())) code = 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "actor %u: %s\n", id, e.what());
    code = 1;
  }
  ::_exit(code);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, std::size_t(p * double(v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--actors") o.actors = std::stoi(v);
    else if (k == "--obs") o.obs = v;
    else if (k == "--seconds") o.seconds = std::stod(v);
    else if (k == "--updates") o.updates = std::stoi(v);
    else if (k == "--gap-ms") o.gap_ms = std::stoi(v);
    else if (k == "--chunk") o.chunk = std::stoi(v);
    else {
      std::cerr << "usage: cider_fleet_bench [--actors N] [--obs perception|depth] [--seconds S] [--updates U] [--gap-ms G] [--chunk C]\n";
      return 2;
    }
  }
  const ObservationSpec spec = spec_of(o.obs);
  RlpdConfig rc;  // the paper's networks: what a broadcast carries
  Rlpd<float> learner(spec, 6, rc, 1);
  LearnerConfig lc;
  lc.endpoint = "tcp://127.0.0.1:*";
  lc.online_capacity = 100000;
  lc.demo_capacity = 10;
  FleetLearner<float> fleet(lc, learner);
  int fds[2];
  if (::pipe(fds) != 0) return 1;
  std::vector<pid_t> pids;
  for (int i = 0; i < o.actors; ++i) {
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(fds[0]);
      actor_main(o, fleet.endpoint(), std::uint32_t(i), fds[1]);
    }
    pids.push_back(pid);
  }
  ::close(fds[1]);
  while (fleet.live_actors() < o.actors) fleet.poll(5);

  // Phase 1: throughput.
  const long long steps0 = fleet.stats().env_steps;
  const auto t0 = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - t0).count() < o.seconds) fleet.poll(1);
  const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
  const long long stored = fleet.stats().env_steps - steps0;
  std::size_t bytes_per = 8 * std::size_t(spec.state_dim) + 4 * 6 + 4 + 1;
  for (const CameraSpec& c : spec.cameras) bytes_per += 2 * std::size_t(c.pixels());

  // Phase 2: broadcasts (version 1 switches the actors over and is not timed).
  // The actors stop sending at version 1; the learner first stores what is still queued (up to
  // the actors' send queues), so that the timed broadcasts measure the idle link.
  fleet.publish();
  for (int quiet = 0; quiet < 4;) quiet = fleet.poll(50) == 0 ? quiet + 1 : 0;
  const long long drained = fleet.stats().env_steps - steps0 - stored;
  double publish_ms = 0;
  for (int u = 0; u < o.updates; ++u) {
    const auto p0 = Clock::now();
    fleet.publish();
    publish_ms += std::chrono::duration<double, std::milli>(Clock::now() - p0).count();
    const auto next = Clock::now() + std::chrono::milliseconds(o.gap_ms);
    while (Clock::now() < next) fleet.poll(1);
  }
  const auto drain = Clock::now() + std::chrono::milliseconds(300);
  while (Clock::now() < drain) fleet.poll(1);
  fleet.broadcast_stop();
  std::vector<double> latency_ms;
  for (pid_t pid : pids) {
    int status = 0;
    while (::waitpid(pid, &status, WNOHANG) == 0) {
      fleet.poll(5);
      fleet.broadcast_stop();
    }
  }
  for (int i = 0; i < o.actors; ++i) {
    std::uint64_t n = 0;
    if (::read(fds[0], &n, 8) != 8) break;
    std::vector<std::uint64_t> v(n);
    if (n && ::read(fds[0], v.data(), 8 * n) != ssize_t(8 * n)) break;
    for (std::uint64_t x : v) latency_ms.push_back(double(x) * 1e-6);
  }
  std::size_t blob = 0;
  for (const std::string& g : default_policy_groups()) blob += 4 * std::size_t(learner.model().store.values(learner.model().store.require_group(g)).size());
  std::printf(
      "{\"actors\": %d, \"obs\": \"%s\", \"seconds\": %.2f, \"transitions_per_s\": %.0f, \"MB_per_s\": %.1f, "
      "\"bytes_per_transition\": %zu, \"rejected\": %lld, \"dropped_episodes\": %lld, \"param_bytes\": %zu, "
      "\"publish_ms_mean\": %.3f, \"latency_ms_median\": %.3f, \"latency_ms_p90\": %.3f, \"latency_ms_max\": %.3f, "
      "\"latency_samples\": %zu, \"param_sends_dropped\": %lld, \"drained_after_window\": %lld}\n",
      o.actors, o.obs.c_str(), elapsed, double(stored) / elapsed, double(stored) * double(bytes_per) / elapsed / 1e6, bytes_per,
      fleet.stats().rejected, fleet.stats().dropped_episodes, blob, publish_ms / o.updates, percentile(latency_ms, 0.5),
      percentile(latency_ms, 0.9), percentile(latency_ms, 1.0), latency_ms.size(), fleet.stats().param_sends_dropped, drained);
  return 0;
}
