// Actors and a learner on loopback TCP: transitions into the buffers with the trainer's rules,
// parameter versions back; malformed and mismatched messages counted; an actor killed mid-episode
// (SIGKILL of a child process) and restarted; the learner restarted; a slow actor; CurveZMQ; an
// OnlineTrainer fed by an actor (FleetEpisodes).
// Every wait is bounded (a few seconds at most).
#include <doctest/doctest.h>

#include "../test_util.hpp"
#include "cider/env/point_reach.hpp"
#include "cider/fleet/actor.hpp"
#include "cider/fleet/fleet_episodes.hpp"
#include "cider/fleet/learner.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <thread>

using namespace cider;
using namespace cider::fleet;

namespace {

RlpdConfig small_rlpd(int width = 16) {
  RlpdConfig c;
  c.model.trunk_features = width;
  c.model.actor_trunk.hidden = {width, width};
  c.model.critic_mlp.hidden = {width, width};
  c.batch_size = 16;
  c.target_entropy = -1.0;
  return c;
}

struct Setup {
  PointReach env{point_reach_task(0, 3)};
  PointReachOperator op{env, 100};
  RlpdConfig rlpd;
  Rlpd<float> learner;
  explicit Setup(int width = 16, std::uint64_t seed = 1) : rlpd(small_rlpd(width)), learner(env.observation_spec(), env.action_dim(), rlpd, seed) {
    env.set_operator(&op);
  }
  LearnerConfig learner_config(const std::string& endpoint = "tcp://127.0.0.1:*") const {
    LearnerConfig c;
    c.endpoint = endpoint;
    c.publish_every = 2;
    c.online_capacity = 5000;
    c.demo_capacity = 5000;
    return c;
  }
  std::unique_ptr<FleetActor<float>> actor(const std::string& endpoint, std::uint32_t id, std::uint32_t chunk = 8,
                                           const CurveConfig& curve = {}) const {
    ActorConfig c;
    c.endpoint = endpoint;
    c.actor_id = id;
    c.chunk = chunk;
    c.heartbeat_ms = 200;
    c.curve = curve;
    return std::make_unique<FleetActor<float>>(c, env.observation_spec(), env.action_dim(), rlpd.model, 7);
  }
};

using Clock = std::chrono::steady_clock;

// Polls the learner and the actors until pred() holds or `seconds` pass; returns pred().
template <class Pred>
bool pump(FleetLearner<float>* learner, const std::vector<FleetActor<float>*>& actors, Pred pred, double seconds = 5) {
  const auto until = Clock::now() + std::chrono::duration<double>(seconds);
  while (!pred()) {
    if (Clock::now() > until) return false;
    if (learner) learner->poll(1);
    else std::this_thread::sleep_for(std::chrono::milliseconds(1));
    for (FleetActor<float>* a : actors) a->poll();
  }
  return true;
}

// A bare DEALER socket on a learner's endpoint: hand-made messages out, the learner's answers in.
struct RawPeer {
  zmq::context_t ctx{1};
  zmq::socket_t socket{ctx, zmq::socket_type::dealer};
  explicit RawPeer(const std::string& endpoint) {
    socket.set(zmq::sockopt::linger, 0);
    socket.connect(endpoint);
  }
  void send(const std::vector<std::uint8_t>& bytes) { socket.send(zmq::buffer(bytes), zmq::send_flags::none); }
  // Polls the learner until a message arrives (true) or `ms` milliseconds pass (false).
  bool receive(FleetLearner<float>& learner, zmq::message_t& m, int ms) {
    zmq::pollitem_t item{socket.handle(), 0, ZMQ_POLLIN, 0};
    for (const auto until = Clock::now() + std::chrono::milliseconds(ms); Clock::now() < until;) {
      learner.poll(1);
      if (zmq::poll(&item, 1, std::chrono::milliseconds(1)) > 0 && socket.recv(m)) return true;
    }
    return false;
  }
};

// Runs the policy with the env's operator for at most max_steps steps (the whole episode if
// negative), recording every transition; returns the steps taken.
int run_episode(FleetActor<float>& a, Env& env, std::uint64_t seed, int max_steps = -1, int* interventions = nullptr) {
  Observation obs = env.reset(seed);
  int steps = 0;
  for (bool done = false; !done && (max_steps < 0 || steps < max_steps);) {
    a.poll();
    const Vector action = a.act(obs, false).cast<float>();
    const StepResult s = env.step(action);
    a.record(obs, s);
    if (interventions && s.intervened) ++*interventions;
    done = s.terminated || s.truncated;
    obs = s.observation;
    ++steps;
  }
  return steps;
}

bool same_policy(const ParamStore<float>& a, const ParamStore<float>& b) {
  for (const std::string& g : default_policy_groups())
    if (a.values(a.require_group(g)) != b.values(b.require_group(g))) return false;
  return true;
}

std::string port_of(const std::string& endpoint) { return endpoint.substr(endpoint.rfind(':') + 1); }

}  // namespace

TEST_CASE("an actor streams episodes to the learner and acts with the versions it publishes") {
  Setup s;
  FleetLearner<float> fleet(s.learner_config(), s.learner);
  auto actor = s.actor(fleet.endpoint(), 1);
  REQUIRE(pump(&fleet, {actor.get()}, [&] { return actor->connected() && fleet.live_actors() == 1; }));
  int steps = 0, interventions = 0;
  for (int e = 0; e < 3; ++e) steps += run_episode(*actor, s.env, 10 + e, -1, &interventions);
  REQUIRE(pump(&fleet, {actor.get()}, [&] { return fleet.stats().episodes == 3; }));
  CHECK(fleet.stats().env_steps == steps);
  CHECK(fleet.online().size() == steps);
  CHECK(fleet.stats().interventions == interventions);
  CHECK(fleet.demo().size() == interventions);  // interventions into both buffers
  CHECK(fleet.stats().rejected == 0);
  CHECK(pump(&fleet, {actor.get()}, [&] { return actor->pending_episodes() == 0; }));  // acknowledged

  for (int i = 0; i < 6; ++i) REQUIRE(fleet.step());
  CHECK(fleet.stats().learner_steps == 6);
  CHECK(fleet.stats().version == 3);  // every 2 steps
  REQUIRE(pump(&fleet, {actor.get()}, [&] { return actor->param_version() == 3; }));
  CHECK(same_policy(actor->model().store, s.learner.model().store));
  // the actor's action is the learner's policy's action
  PolicyRunner<float> reference(s.learner.model().encoder, s.learner.model().policy, s.learner.model().store);
  const Observation& obs = s.env.reset(3);
  CHECK((actor->act(obs, true) - reference.act(obs, true)).norm() < 1e-6f);
  CHECK(fleet.stats().param_sends_dropped == 0);
}

TEST_CASE("malformed, mismatched and unannounced messages are rejected, counted and answered") {
  Setup s;
  FleetLearner<float> fleet(s.learner_config(), s.learner);
  RawPeer raw(fleet.endpoint());
  const auto answer = [&]() -> Ack {
    zmq::message_t m;
    if (!raw.receive(fleet, m, 3000)) FAIL("no answer from the learner");
    return decode_ack(m.data(), m.size());
  };

  raw.send({1, 2, 3});
  Ack a = answer();
  CHECK(a.status == AckStatus::rejected);
  CHECK(test::contains(a.text, "truncated"));
  CHECK(fleet.stats().decode_errors == 1);

  Hello h;
  h.actor_id = 5;
  h.actor_session = 42;
  h.state_dim = 6;
  h.action_dim = 2;
  std::vector<std::uint8_t> bytes;
  encode(h, bytes);
  bytes[4] = 9;  // schema 9
  raw.send(bytes);
  a = answer();
  CHECK(test::contains(a.text, "schema 9"));
  CHECK(fleet.stats().decode_errors == 2);

  h.state_dim = 7;
  encode(h, bytes);
  raw.send(bytes);
  a = answer();
  CHECK(a.status == AckStatus::rejected);
  CHECK(test::contains(a.text, "spec mismatch: actor has state_dim 7"));
  CHECK(fleet.stats().spec_mismatches == 1);

  h.state_dim = 6;
  h.layout_hash = 1;
  encode(h, bytes);
  raw.send(bytes);
  a = answer();
  CHECK(test::contains(a.text, "parameter layout mismatch"));
  CHECK(fleet.stats().spec_mismatches == 2);

  TransitionBatch b;
  b.reserve_for(s.env.observation_spec(), 2, 1);
  b.actor_id = 5;
  b.actor_session = 42;
  b.count = 1;
  b.flag[0] = flags::truncated | flags::episode_end;
  encode(b, bytes);
  raw.send(bytes);
  a = answer();
  CHECK(a.status == AckStatus::hello_required);
  CHECK(fleet.stats().unregistered == 1);
  CHECK(fleet.stats().rejected == 5);
  CHECK(fleet.online().size() == 0);  // nothing written

  // the learner goes on serving a proper actor
  auto actor = s.actor(fleet.endpoint(), 1);
  const int steps = run_episode(*actor, s.env, 1);
  REQUIRE(pump(&fleet, {actor.get()}, [&] { return fleet.stats().episodes == 1; }));
  CHECK(fleet.online().size() == steps);
}

TEST_CASE("an actor acting with another learner session's parameters is sent ours at every hello until it has them") {
  Setup s;
  FleetLearner<float> fleet(s.learner_config(), s.learner);
  RawPeer raw(fleet.endpoint());
  // The kinds of the learner's answers to one hello (an ack, then parameters if it sends them).
  const auto answers_to = [&](const Hello& h) {
    std::vector<std::uint8_t> bytes;
    encode(h, bytes);
    raw.send(bytes);
    std::vector<Kind> kinds;
    for (zmq::message_t m; raw.receive(fleet, m, 300);) kinds.push_back(peek_kind(m.data(), m.size()));
    return kinds;
  };
  const ActorCritic<float> model(s.env.observation_spec(), s.env.action_dim(), s.rlpd.model, 7);
  Hello h;
  h.actor_id = 5;
  h.actor_session = 42;
  h.state_dim = std::uint32_t(s.env.observation_spec().state_dim);
  h.action_dim = std::uint32_t(s.env.action_dim());
  h.layout_hash = parameter_layout_hash(policy_layout(model.store, default_policy_groups()), Dtype::f32);
  h.have_version = 7;          // a higher number than this learner's version 0 ...
  h.param_session = 0xabcdef;  // ... from another learner session
  REQUIRE(fleet.stats().version == 0);
  const std::vector<Kind> ack_and_params{Kind::ack, Kind::parameters};
  CHECK(answers_to(h) == ack_and_params);  // a new actor
  CHECK(answers_to(h) == ack_and_params);  // the same connection: still another session's parameters
  h.have_version = 0;
  h.param_session = fleet.session();
  CHECK(answers_to(h) == std::vector<Kind>{Kind::ack});  // ours and the newest: nothing to send
  CHECK(fleet.stats().rejected == 0);
}

TEST_CASE("an actor killed mid-episode: the learner goes on, the partial episode is dropped, a restarted actor rejoins") {
  Setup s;
  LearnerConfig lc = s.learner_config();
  lc.actor_timeout_ms = 400;
  // The actor process is forked before the learner exists: a process with running threads (the
  // learner's ZeroMQ I/O thread) must not fork and go on (a lock held at the fork, e.g. the
  // sanitizers' allocator's, stays held in the child). The child learns the endpoint by a pipe.
  int to_child[2], pipe_fd[2];
  REQUIRE(::pipe(to_child) == 0);
  REQUIRE(::pipe(pipe_fd) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {  // the actor process: one whole episode, then part of one, then it waits to be killed
    int code = 0;
    try {
      ::close(pipe_fd[0]);
      ::close(to_child[1]);
      char address[256] = {};
      if (::read(to_child[0], address, sizeof address - 1) <= 0) ::_exit(3);
      Setup cs;
      auto actor = cs.actor(address, 1, 4);
      while (!actor->connected()) actor->poll_wait(5);
      int full = run_episode(*actor, cs.env, 1);
      const int partial = run_episode(*actor, cs.env, 2, 10);  // 10 steps of an episode that lasts longer
      while (actor->pending_episodes() > 1) actor->poll_wait(5);  // the full one acknowledged
      int msg[2] = {full, partial};
      if (::write(pipe_fd[1], msg, sizeof msg) != sizeof msg) code = 2;
      for (;;) actor->poll_wait(100);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "the actor process failed: %s\n", e.what());
      code = 1;
    }
    ::_exit(code);
  }
  ::close(pipe_fd[1]);
  ::close(to_child[0]);
  FleetLearner<float> fleet(lc, s.learner);
  const std::string endpoint = fleet.endpoint();
  REQUIRE(::write(to_child[1], endpoint.data(), endpoint.size()) == ssize_t(endpoint.size()));
  ::close(to_child[1]);
  int msg[2] = {0, 0};
  bool got = false;
  const auto until = Clock::now() + std::chrono::seconds(10);
  while (!got && Clock::now() < until) {
    fleet.poll(1);
    pollfd p{pipe_fd[0], POLLIN, 0};
    if (::poll(&p, 1, 0) > 0) got = ::read(pipe_fd[0], msg, sizeof msg) == sizeof msg;
  }
  ::close(pipe_fd[0]);
  const auto kill_child = [&] {
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
  };
  if (!got) kill_child();
  REQUIRE(got);
  const int full = msg[0], partial = msg[1];
  REQUIRE(partial == 10);
  // two 4-transition chunks of the partial episode are staged, not stored
  REQUIRE(pump(&fleet, {}, [&] { return fleet.staged_transitions(1) == 8; }));
  CHECK(fleet.online().size() == full);
  kill_child();

  // the learner goes on: learner steps and publishing without the actor
  for (int i = 0; i < 4; ++i) CHECK(fleet.step());
  REQUIRE(pump(&fleet, {}, [&] { return fleet.stats().actors_timed_out == 1; }));
  CHECK(fleet.stats().dropped_episodes == 1);
  CHECK(fleet.stats().dropped_transitions == 8);
  CHECK(fleet.online().size() == full);  // never half-stored
  CHECK(fleet.live_actors() == 0);

  // a restarted actor with the same id rejoins (a new session) and is served
  auto again = s.actor(endpoint, 1, 4);
  REQUIRE(pump(&fleet, {again.get()}, [&] { return again->connected() && again->param_version() == fleet.stats().version; }));
  CHECK(fleet.stats().actors_joined == 2);
  const int steps = run_episode(*again, s.env, 3);
  REQUIRE(pump(&fleet, {again.get()}, [&] { return fleet.stats().episodes == 2; }));
  CHECK(fleet.online().size() == full + steps);
}

TEST_CASE("a restarted actor replaces its old session: the old partial episode is dropped at once") {
  Setup s;
  FleetLearner<float> fleet(s.learner_config(), s.learner);
  auto first = s.actor(fleet.endpoint(), 2, 4);
  REQUIRE(pump(&fleet, {first.get()}, [&] { return first->connected(); }));
  run_episode(*first, s.env, 2, 9);  // two chunks sent, one transition kept back
  REQUIRE(pump(&fleet, {first.get()}, [&] { return fleet.staged_transitions(2) == 8; }));
  first.reset();  // the process is gone (its socket closed without a goodbye)
  auto second = s.actor(fleet.endpoint(), 2, 4);
  REQUIRE(pump(&fleet, {second.get()}, [&] { return second->connected(); }));
  CHECK(fleet.stats().dropped_episodes == 1);
  CHECK(fleet.stats().dropped_transitions == 8);
  CHECK(fleet.online().size() == 0);
}

TEST_CASE("the learner restarted: the actor keeps acting with its last parameters, reconnects and resends") {
  Setup s;
  std::string endpoint;
  auto fleet = std::make_unique<FleetLearner<float>>(s.learner_config(), s.learner);
  endpoint = "tcp://127.0.0.1:" + port_of(fleet->endpoint());
  auto actor = s.actor(endpoint, 1);
  run_episode(*actor, s.env, 1);
  REQUIRE(pump(fleet.get(), {actor.get()}, [&] { return fleet->stats().episodes == 1; }));
  for (int i = 0; i < 4; ++i) fleet->step();
  REQUIRE(pump(fleet.get(), {actor.get()}, [&] { return actor->param_version() == 2; }));
  const ParamStore<float> before = actor->model().store;
  const std::uint64_t old_session = actor->learner_session();
  fleet.reset();  // the learner process is gone

  // the control loop goes on with the last parameters; the episode waits in the actor
  const int steps = run_episode(*actor, s.env, 2);
  CHECK(actor->param_version() == 2);
  CHECK(same_policy(actor->model().store, before));
  CHECK(actor->pending_episodes() == 1);

  // a new learner (other initial parameters) on the same address
  Rlpd<float> other(s.env.observation_spec(), s.env.action_dim(), s.rlpd, 99);
  LearnerConfig lc = s.learner_config(endpoint);
  FleetLearner<float> restarted(lc, other);
  REQUIRE(pump(&restarted, {actor.get()}, [&] { return restarted.stats().episodes == 1; }, 8));
  CHECK(restarted.online().size() == steps);
  CHECK(actor->learner_session() != old_session);
  CHECK(actor->stats().learner_changes >= 1);
  REQUIRE(pump(&restarted, {actor.get()}, [&] { return same_policy(actor->model().store, other.model().store); }));
  CHECK(actor->param_version() == 0);  // the new learner's initial version
  CHECK(pump(&restarted, {actor.get()}, [&] { return actor->pending_episodes() == 0; }));
}

TEST_CASE("the learner killed between saves and resumed: no acknowledged episode is lost, none is stored twice") {
  Setup s;
  const test::TempDir tmp("cider_fleet_resume");
  const std::string saved = (tmp.path / "learner").string();
  LearnerConfig lc = s.learner_config();
  lc.acknowledge_saved_only = true;
  auto fleet = std::make_unique<FleetLearner<float>>(lc, s.learner);
  lc.endpoint = "tcp://127.0.0.1:" + port_of(fleet->endpoint());
  auto actor = s.actor(lc.endpoint, 1);
  Eigen::Index steps = 0;
  for (int e = 0; e < 2; ++e) steps += run_episode(*actor, s.env, 10 + std::uint64_t(e));
  REQUIRE(pump(fleet.get(), {actor.get()}, [&] { return fleet->stats().episodes == 2; }));
  for (int i = 0; i < 3; ++i) REQUIRE(fleet->step());
  CHECK(actor->pending_episodes() == 2);  // stored, not saved: not acknowledged yet
  fleet->save(saved);
  REQUIRE(pump(fleet.get(), {actor.get()}, [&] { return actor->pending_episodes() == 0; }));
  const ParamStore<float> at_save = s.learner.model().store;
  const Matrix<float> states_at_save = fleet->online().states().leftCols(steps);

  const Eigen::Index before_kill = steps;
  for (int e = 2; e < 4; ++e) steps += run_episode(*actor, s.env, 10 + std::uint64_t(e));
  REQUIRE(pump(fleet.get(), {actor.get()}, [&] { return fleet->stats().episodes == 4; }));
  CHECK(actor->pending_episodes() == 2);
  fleet.reset();  // killed: episodes 3 and 4 were stored but never saved

  Rlpd<float> fresh(s.env.observation_spec(), s.env.action_dim(), s.rlpd, 99);
  FleetLearner<float> resumed(lc, fresh);
  resumed.resume(saved);
  CHECK(resumed.stats().episodes == 2);
  CHECK(resumed.stats().learner_steps == 3);
  CHECK(resumed.online().size() == before_kill);
  for (int g = 0; g < at_save.num_groups(); ++g) CHECK(fresh.model().store.values(g) == at_save.values(g));
  // the actor notices the new learner and resends what was not acknowledged
  REQUIRE(pump(&resumed, {actor.get()}, [&] { return resumed.stats().episodes == 4; }, 8));
  CHECK(resumed.online().size() == steps);
  CHECK(resumed.online().states().leftCols(before_kill) == states_at_save);
  CHECK(actor->pending_episodes() == 2);
  resumed.save(saved);
  CHECK(pump(&resumed, {actor.get()}, [&] { return actor->pending_episodes() == 0; }));
  // more resends of what is stored are recognised and not stored again
  CHECK(resumed.stats().dropped_episodes == 0);
  CHECK(resumed.online().size() == steps);

  // not a fleet checkpoint: refused, naming what is missing, and nothing changes
  const std::string other = (tmp.path / "other").string();
  {
    CheckpointWriter w(other);
    s.learner.save(w);
    w.commit();
  }
  Rlpd<float> third(s.env.observation_spec(), s.env.action_dim(), s.rlpd, 5);
  LearnerConfig lc3 = s.learner_config();
  FleetLearner<float> refusing(lc3, third);
  CHECK_THROWS_WITH(refusing.resume(other), doctest::Contains("replay/online"));
  CHECK(refusing.stats().learner_steps == 0);
  CHECK(refusing.online().size() == 0);
}

TEST_CASE("a slow actor does not stall the learner, and catches up when it polls again") {
  Setup s(256);  // ~0.5 MB of parameters per update: a stalled reader's queues fill quickly
  LearnerConfig lc = s.learner_config();
  FleetLearner<float> fleet(lc, s.learner);
  auto fast = s.actor(fleet.endpoint(), 1);
  auto slow = s.actor(fleet.endpoint(), 2);
  REQUIRE(pump(&fleet, {fast.get(), slow.get()}, [&] { return fast->connected() && slow->connected() && fleet.live_actors() == 2; }));
  REQUIRE(pump(&fleet, {fast.get(), slow.get()}, [&] { return slow->param_version() == 0 && slow->stats().params_applied == 1; }));
  // 200 broadcasts while `slow` never reads its socket
  const auto start = Clock::now();
  for (int i = 0; i < 200; ++i) {
    fleet.publish();
    fleet.poll(0);
    fast->poll();
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  MESSAGE("200 broadcasts with a stalled actor: " << seconds << " s, " << fleet.sends_dropped(2) << " sends to it dropped, "
                                                   << fleet.sends_dropped(1) << " to the polling one");
  CHECK(seconds < 5.0);
  CHECK(fleet.sends_dropped(2) > 100);  // most updates to the stalled actor were dropped, not waited for
  REQUIRE(pump(&fleet, {fast.get()}, [&] { return fast->param_version() == 200; }));
  // the slow actor polls again: it applies the newest it has and is brought up to date by its heartbeat
  REQUIRE(pump(&fleet, {fast.get(), slow.get()}, [&] { return slow->param_version() == 200; }));
  CHECK(slow->stats().params_applied < 200);
  CHECK(same_policy(slow->model().store, s.learner.model().store));
}

TEST_CASE("CurveZMQ: only actors with an authorised key reach the learner") {
  if (!curve_available()) {
    MESSAGE("this libzmq has no CURVE support: skipped");
    return;
  }
  test::TempDir dir("fleet-curve");
  const auto key = [&](const std::string& n) { return (dir / n).string(); };
  write_curve_keypair(key("learner.key"), key("learner.key_secret"));
  write_curve_keypair(key("robot.key"), key("robot.key_secret"));
  write_curve_keypair(key("intruder.key"), key("intruder.key_secret"));
  {
    std::ofstream out(key("authorized_keys"));
    out << "# the robots allowed to feed this learner\n" << read_curve_key(key("robot.key")) << "  robot-1\n";
  }
  // '#' is a Z85 character: a key containing it is still a key, not a comment
  {
    std::ofstream out(key("hash_keys"));
    out << "  # comment\n" << "rq:rM>}U?@L#s47E1%kR.o@n%FcmmsL/@{H8]yf7  with-hash\n";
  }
  CHECK(read_authorized_keys(key("hash_keys")) == std::set<std::string>{"rq:rM>}U?@L#s47E1%kR.o@n%FcmmsL/@{H8]yf7"});
  CHECK((std::filesystem::status(key("learner.key_secret")).permissions() & std::filesystem::perms::others_read) ==
        std::filesystem::perms::none);
  Setup s;
  LearnerConfig lc = s.learner_config();
  lc.curve.public_key_file = key("learner.key");
  lc.curve.secret_key_file = key("learner.key_secret");
  lc.curve.authorized_keys_file = key("authorized_keys");
  FleetLearner<float> fleet(lc, s.learner);

  CurveConfig robot{key("robot.key"), key("robot.key_secret"), key("learner.key"), ""};
  CurveConfig intruder{key("intruder.key"), key("intruder.key_secret"), key("learner.key"), ""};
  auto good = s.actor(fleet.endpoint(), 1, 8, robot);
  auto bad = s.actor(fleet.endpoint(), 2, 8, intruder);
  auto plain = s.actor(fleet.endpoint(), 3);
  REQUIRE(pump(&fleet, {good.get(), bad.get(), plain.get()}, [&] { return good->connected() && fleet.stats().zap_denied > 0; }));
  const int steps = run_episode(*good, s.env, 1);
  run_episode(*bad, s.env, 2);
  run_episode(*plain, s.env, 3);
  REQUIRE(pump(&fleet, {good.get(), bad.get(), plain.get()}, [&] { return fleet.stats().episodes == 1; }));
  pump(&fleet, {good.get(), bad.get(), plain.get()}, [] { return false; }, 0.5);  // give the others every chance
  CHECK(fleet.live_actors() == 1);
  CHECK(fleet.stats().episodes == 1);
  CHECK(fleet.online().size() == steps);
  CHECK(!bad->connected());
  CHECK(!plain->connected());
  CHECK(bad->stats().params_applied == 0);
  CHECK(plain->stats().params_applied == 0);
  CHECK(good->stats().params_applied >= 1);

  const std::string bad_key = key("short.key");
  std::ofstream(bad_key) << "tooshort\n";
  CHECK_THROWS_WITH_AS(read_curve_key(bad_key), doctest::Contains("short.key': expected one 40-character Z85 key, found 8"),
                       std::runtime_error);
}

TEST_CASE("pacing: the actor waits while the learner owes learner steps, and the learner publishes when it has caught up") {
  Setup s;
  LearnerConfig lc = s.learner_config();
  lc.max_learner_steps_per_env_step = 1;
  lc.publish_every = 1000;  // only the publish on catching up
  FleetLearner<float> fleet(lc, s.learner);
  ActorConfig ac;
  ac.endpoint = fleet.endpoint();
  ac.actor_id = 1;
  ac.chunk = 50;
  ac.max_backlog = 4;
  ac.max_wait_ms = 300;
  FleetActor<float> actor(ac, s.env.observation_spec(), s.env.action_dim(), s.rlpd.model, 7);
  REQUIRE(pump(&fleet, {&actor}, [&] { return actor.connected() && actor.stats().params_applied == 1; }));
  s.env.set_operator(nullptr);
  Observation obs = s.env.reset(5);
  int steps = 0;
  const auto take_step = [&] {
    const StepResult r = s.env.step(Vector::Constant(2, 0.01f));  // too slow to end the episode
    actor.record(obs, r);
    obs = r.observation;
    ++steps;
  };
  for (int i = 0; i < 5; ++i) {
    CHECK(actor.pace());  // 0 + 0..4 steps since version 0 <= 4
    take_step();
  }
  // 0 + 5 > 4: the partial chunk goes out and the actor waits; no one serves the learner: timeout
  const auto t0 = Clock::now();
  CHECK(!actor.pace());
  const double waited = std::chrono::duration<double>(Clock::now() - t0).count();
  CHECK(waited >= 0.29);
  CHECK(waited < 2.0);
  CHECK(actor.stats().stale_timeouts == 1);
  // the learner counts the staged steps, makes exactly as many learner steps (demo buffer empty,
  // the episode not stored yet: it waits for stored data) ...
  REQUIRE(pump(&fleet, {}, [&] { return fleet.stats().received_steps == 5; }));
  CHECK(fleet.staged_transitions(1) == 5);
  CHECK(fleet.backlog() == 5);
  CHECK(!fleet.step());  // nothing stored yet
  // ... once there is stored data: here a finished episode
  for (bool done = false; !done;) {
    const StepResult r = s.env.step(Vector::Constant(2, 0.01f));
    actor.record(obs, r);
    obs = r.observation;
    ++steps;
    done = r.terminated || r.truncated;
  }
  REQUIRE(pump(&fleet, {&actor}, [&] { return fleet.stats().episodes == 1; }));
  while (fleet.step()) {
  }
  CHECK(fleet.stats().learner_steps == steps);  // the ratio, exactly
  CHECK(fleet.stats().version == 1);           // published on catching up
  CHECK(fleet.backlog() == 0);
  REQUIRE(pump(&fleet, {&actor}, [&] { return actor.param_version() == 1; }));
  CHECK(actor.learner_backlog() == 0);
  CHECK(actor.pace());
}

TEST_CASE("configuration and address errors are clear") {
  Setup s;
  FleetLearner<float> fleet(s.learner_config(), s.learner);
  LearnerConfig taken = s.learner_config(fleet.endpoint());
  const std::string expected = "cannot bind '" + fleet.endpoint() + "'";
  CHECK_THROWS_WITH_AS(FleetLearner<float>(taken, s.learner), doctest::Contains(expected.c_str()), std::runtime_error);
  LearnerConfig bad = s.learner_config();
  bad.publish_every = 0;
  CHECK_THROWS_WITH_AS(FleetLearner<float>(bad, s.learner), doctest::Contains("publish_every"), std::invalid_argument);
  ActorConfig ac;
  ac.endpoint = "nonsense://x";
  CHECK_THROWS_WITH_AS(FleetActor<float>(ac, s.env.observation_spec(), 2, s.rlpd.model, 1), doctest::Contains("cannot connect to 'nonsense://x'"),
                       std::runtime_error);
  ac.endpoint = fleet.endpoint();
  ac.chunk = 0;
  CHECK_THROWS_WITH_AS(FleetActor<float>(ac, s.env.observation_spec(), 2, s.rlpd.model, 1), doctest::Contains("chunk"),
                       std::invalid_argument);
}

TEST_CASE("an OnlineTrainer learns from actors' episodes (FleetEpisodes): counts, ratio, hooks, stop at the end") {
  Setup s;
  TrainerConfig tc;
  tc.demonstrations = 2;
  tc.max_env_steps = 600;
  tc.eval_interval = 200;
  tc.eval_episodes = 3;
  tc.stop_on_success = false;
  tc.log_interval = 0;
  tc.online_capacity = 5000;
  tc.demo_capacity = 5000;
  OnlineTrainer<float> trainer(s.env, &s.op, s.learner, tc, 11);
  long long hook_calls = 0;
  trainer.set_after_learner_step([&] { ++hook_calls; });

  PointReach actor_env{point_reach_task(0, 3)};
  PointReachOperator actor_op{actor_env, 100};
  actor_env.set_operator(&actor_op);
  std::thread actor_thread;
  std::atomic<bool> actor_saw_stop{false}, actor_had_parameters_first{true};
  int starts = 0, stops = 0;
  fleet::FleetActorHooks<float> hooks;
  hooks.start = [&](const std::string& endpoint) {
    ++starts;
    actor_thread = std::thread([&, endpoint] {
      ActorConfig ac;
      ac.endpoint = endpoint;
      ac.actor_id = 4;
      ac.chunk = 16;
      ac.max_backlog = 2;
      FleetActor<float> a(ac, actor_env.observation_spec(), actor_env.action_dim(), s.rlpd.model, 99);  // another seed: not version 0
      const auto until = Clock::now() + std::chrono::seconds(20);
      while (a.stats().params_applied == 0 && Clock::now() < until) a.poll_wait(5);
      actor_had_parameters_first = a.stats().params_applied > 0;
      for (std::uint64_t e = 0; !a.stop_requested() && Clock::now() < until; ++e) {
        Observation obs = actor_env.reset(100 + e);
        for (bool done = false; !done && !a.stop_requested();) {
          a.poll();
          a.pace();
          const StepResult r = actor_env.step(a.act(obs, false).cast<float>());
          a.record(obs, r);
          done = r.terminated || r.truncated;
          obs = r.observation;
        }
      }
      actor_saw_stop = a.stop_requested();
    });
  };
  hooks.stop = [&](FleetLearner<float>& f) {
    ++stops;
    const auto until = Clock::now() + std::chrono::seconds(10);
    while (!actor_saw_stop && Clock::now() < until) {
      f.poll(5);
      f.broadcast_stop();
    }
    actor_thread.join();
  };
  FleetEpisodes<float> episodes(s.learner_config(), trainer, hooks);
  trainer.set_episode_source(&episodes);
  const TrainerState& st = trainer.run();

  CHECK(starts == 1);
  CHECK(stops == 1);
  CHECK(actor_had_parameters_first);
  CHECK(actor_saw_stop);
  CHECK(st.env_steps >= tc.max_env_steps);
  CHECK(st.env_steps == episodes.stats().env_steps);
  CHECK(st.episodes == episodes.stats().episodes);
  CHECK(st.interventions == episodes.stats().interventions);
  CHECK(trainer.online().size() == st.env_steps);  // the trainer's own buffer holds the actor's episodes
  CHECK(trainer.demo().size() == st.demonstration_transitions + st.interventions);
  CHECK(st.demonstration_transitions > 0);  // recorded by the trainer before the actor started
  CHECK(st.learner_steps == episodes.stats().learner_steps);
  CHECK(hook_calls == st.learner_steps);  // the after-step hook follows every learner step
  CHECK(st.learner_steps <= episodes.stats().received_steps);  // at most the trainer's ratio (1)
  CHECK(st.learner_steps >= st.env_steps - 200);
  CHECK(st.curve.size() == 4);  // evaluations at 0, 200, 400, 600 in the trainer's env
  CHECK(episodes.stats().rejected == 0);
  CHECK(episodes.stats().version >= 1);

  tc.learner_steps_per_env_step = 0;
  OnlineTrainer<float> no_learning(s.env, &s.op, s.learner, tc, 12);
  CHECK_THROWS_WITH_AS(FleetEpisodes<float>(s.learner_config(), no_learning, {}), doctest::Contains("learner_steps_per_env_step"),
                       std::invalid_argument);
}
