#pragma once
// The robot side of a fleet: a process that runs the policy in its control loop and streams its
// transitions to a learner.
//
//   FleetActor<float> actor(config, env.observation_spec(), env.action_dim(), model_config, seed);
//   obs = env.reset(seed);
//   loop: actor.poll();                        // non-blocking: acks, newest parameters, heartbeat
//         a = actor.act(obs, false);           // batch-1 policy, no allocation after warm-up
//         s = env.step(a);  actor.record(obs, s);  obs = s.observation;
//
// act() always uses the newest parameters the actor has. When the learner goes away the actor
// keeps acting with its last parameters (the documented choice: holding still would need a
// task-specific safe action, and the last parameters are the ones the robot already ran), keeps
// its unacknowledged episodes (up to max_pending_episodes, oldest dropped first) and, once it
// reaches a learner again (ZeroMQ reconnects by itself), says hello and resends them. Episodes
// are sent in chunks of `chunk` transitions; the learner stores an episode only when its last
// chunk arrives.

#include "cider/algo/actor_critic.hpp"
#include "cider/fleet/param_blob.hpp"
#include "cider/fleet/transport.hpp"
#include "cider/nn/policy_runner.hpp"

#include <deque>
#include <optional>

namespace cider::fleet {

struct ActorConfig {
  std::string endpoint = "tcp://127.0.0.1:5557";
  std::uint32_t actor_id = 0;
  std::uint32_t chunk = 50;                  // transitions per message; an episode end sends earlier
  int hello_retry_ms = 50;                   // hello interval until the learner answers
  int heartbeat_ms = 500;                    // hello interval once it has
  std::size_t max_pending_episodes = 64;     // kept until acknowledged
  std::size_t max_message_bytes = 256u << 20;
  int receive_hwm = 4;                       // queued incoming messages: an actor needs only the newest parameters
  // Pacing for simulated actors (-1: off). pace() waits, up to max_wait_ms, while the learner's
  // backlog (learner steps it owes its learner-steps-per-env-step ratio, reported with every
  // parameter update) plus this actor's steps since that update exceed max_backlog: the actors then
  // cannot outrun the learner, and the run keeps the ratio a single process would have. A real
  // robot, paced by its control rate, leaves it off.
  long long max_backlog = -1;
  int max_wait_ms = 5000;
  CurveConfig curve;
  std::vector<std::string> groups = default_policy_groups();
};

struct ActorStats {
  long long messages_sent = 0;
  long long send_failures = 0;         // a chunk could not be queued (no learner, or queue full): retried later, in order
  long long episodes_recorded = 0;
  long long episodes_acknowledged = 0;
  long long episodes_resent = 0;
  long long pending_dropped = 0;       // unacknowledged episodes dropped because the queue was full
  long long params_applied = 0;
  long long params_superseded = 0;     // a newer update arrived in the same poll
  long long params_rejected = 0;       // layout or dtype mismatch, or an older version
  long long messages_rejected = 0;     // could not be decoded
  long long acks = 0, rejections = 0;
  long long learner_changes = 0;       // acks from a new learner session
  long long stale_timeouts = 0;        // pace() gave up waiting for the learner
  std::uint64_t last_param_latency_ns = 0;  // learner's send to this actor's apply, same machine's clock
  std::string last_error;
};

template <class T>
class FleetActor {
 public:
  FleetActor(ActorConfig config, const ObservationSpec& spec, int action_dim, const ActorCriticConfig& model, std::uint64_t seed)
      : config_(std::move(config)),
        spec_(spec),
        action_dim_(action_dim),
        model_(spec, action_dim, model, seed),
        runner_(model_.encoder, model_.policy, model_.store, seed),
        context_(1),
        socket_(context_, zmq::socket_type::dealer),
        session_(random_session()) {
    if (config_.receive_hwm < 1 || config_.heartbeat_ms < 1 || config_.hello_retry_ms < 1 || config_.max_pending_episodes < 1)
      throw std::invalid_argument("FleetActor: receive_hwm, heartbeat_ms, hello_retry_ms and max_pending_episodes must be at least 1");
    if (config_.chunk < 1 || config_.chunk > kMaxChunk)
      throw std::invalid_argument("FleetActor: chunk must be in [1, " + std::to_string(kMaxChunk) + "], found " +
                                  std::to_string(config_.chunk));
    staging_.reserve_for(spec_, action_dim_, config_.chunk);
    layout_hash_ = parameter_layout_hash(policy_layout(model_.store, config_.groups), dtype_of<T>());
    char id[64];
    std::snprintf(id, sizeof id, "actor-%u-%016llx", config_.actor_id, static_cast<unsigned long long>(session_));
    socket_.set(zmq::sockopt::routing_id, std::string(id));
    socket_.set(zmq::sockopt::linger, 0);
    socket_.set(zmq::sockopt::immediate, 1);  // no queueing towards a learner that is not there: we resend
    socket_.set(zmq::sockopt::maxmsgsize, std::int64_t(config_.max_message_bytes));
    socket_.set(zmq::sockopt::rcvhwm, config_.receive_hwm);
    socket_.set(zmq::sockopt::reconnect_ivl, 100);
    socket_.set(zmq::sockopt::reconnect_ivl_max, 1000);
    if (config_.curve.enabled()) {
      if (!curve_available()) throw std::runtime_error("FleetActor: CurveZMQ requested, but this libzmq has no CURVE support");
      socket_.set(zmq::sockopt::curve_publickey, read_curve_key(config_.curve.public_key_file));
      socket_.set(zmq::sockopt::curve_secretkey, read_curve_key(config_.curve.secret_key_file));
      if (config_.curve.server_public_key_file.empty())
        throw std::invalid_argument("FleetActor: CurveZMQ needs curve.server_public_key_file (the learner's public key)");
      socket_.set(zmq::sockopt::curve_serverkey, read_curve_key(config_.curve.server_public_key_file));
    }
    try {
      socket_.connect(config_.endpoint);
    } catch (const zmq::error_t& e) {
      throw std::runtime_error("FleetActor: cannot connect to '" + config_.endpoint + "': " + e.what());
    }
    staging_.actor_id = config_.actor_id;
    staging_.actor_session = session_;
  }

  // The policy's action for `obs` with the newest parameters (deterministic: tanh of the mean).
  const VectorX<T>& act(const Observation& obs, bool deterministic) { return runner_.act(obs, deterministic); }
  void seed_policy(std::uint64_t s) { runner_.seed(s); }

  // Appends the transition (obs, s) to the current episode; sends a chunk when it is full or the
  // episode ended (s.terminated or s.truncated). `demonstration` marks a full operator
  // demonstration (stored in the demo buffer only); an episode is all demonstration or none.
  void record(const Observation& obs, const StepResult& s, bool demonstration = false) {
    const std::uint32_t i = staging_.count;
    if (i == 0) {
      staging_.param_version = version_;
      staging_.episode_id = episode_;
      staging_.chunk_index = chunk_index_;
    }
    if (obs.state.size() != spec_.state_dim || s.observation.state.size() != spec_.state_dim || s.action.size() != action_dim_ ||
        obs.images.size() != spec_.cameras.size() || s.observation.images.size() != spec_.cameras.size())
      throw std::invalid_argument("FleetActor::record: observation or action does not match the actor's spec");
    const std::size_t sd = std::size_t(spec_.state_dim), ad = std::size_t(action_dim_);
    Eigen::Map<Vector>(staging_.state.data() + i * sd, Eigen::Index(sd)) = obs.state;
    Eigen::Map<Vector>(staging_.next_state.data() + i * sd, Eigen::Index(sd)) = s.observation.state;
    Eigen::Map<Vector>(staging_.action.data() + i * ad, Eigen::Index(ad)) = s.action;
    for (std::size_t c = 0; c < staging_.pixels.size(); ++c) {
      const std::size_t p = staging_.pixels[c];
      if (obs.images[c].size() != p || s.observation.images[c].size() != p)
        throw std::invalid_argument("FleetActor::record: camera " + std::to_string(c) + " image has the wrong size");
      std::memcpy(staging_.image[c].data() + i * p, obs.images[c].data(), p);
      std::memcpy(staging_.next_image[c].data() + i * p, s.observation.images[c].data(), p);
    }
    staging_.reward[i] = float(s.reward);
    const bool end = s.terminated || s.truncated;
    staging_.flag[i] = std::uint8_t((s.intervened ? flags::intervened : 0) | (s.terminated ? flags::terminated : 0) |
                                    (s.truncated ? flags::truncated : 0) | (end ? flags::episode_end : 0) |
                                    (demonstration ? flags::demonstration : 0));
    staging_.count = i + 1;
    if (!demonstration) ++steps_since_version_;
    if (end || staging_.count == config_.chunk) flush(end);
  }

  // Call before every step (a simulated actor; a robot leaves pacing off): with max_backlog >= 0,
  // while the learner's reported backlog plus this actor's steps since those parameters exceed
  // max_backlog, sends the partial chunk (so the learner counts those steps) and waits, polling,
  // for newer parameters, at most max_wait_ms. Returns false on a timeout.
  bool pace() {
    if (config_.max_backlog < 0 || !over_backlog()) return true;
    if (staging_.count > 0) flush(false);
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(config_.max_wait_ms);
    while (over_backlog() && !stop_) {
      if (std::chrono::steady_clock::now() > until) {
        ++stats_.stale_timeouts;
        return false;
      }
      poll_wait(1);
    }
    return true;
  }

  // Non-blocking: handles every waiting ack and parameter update (only the newest update is
  // applied), and says hello when due. Returns true when new parameters were applied.
  bool poll() {
    zmq::message_t m, newest_params;
    bool have_params = false;
    while (try_recv(socket_, m)) {
      discard_more(socket_);
      try {
        const Kind k = peek_kind(m.data(), m.size());
        if (k == Kind::parameters) {
          if (have_params) ++stats_.params_superseded;
          newest_params.move(m);
          have_params = true;
        } else if (k == Kind::ack) {
          handle_ack(decode_ack(m.data(), m.size()));
        } else {
          throw DecodeError(std::string("fleet: an actor does not accept ") + kind_name(std::uint16_t(k)) + " messages");
        }
      } catch (const DecodeError& e) {
        ++stats_.messages_rejected;
        stats_.last_error = e.what();
      }
    }
    bool applied = false;
    if (have_params) applied = apply_parameters(newest_params);
    send_pending();
    const auto now = std::chrono::steady_clock::now();
    const int interval = acknowledged_ ? config_.heartbeat_ms : config_.hello_retry_ms;
    if (now - last_hello_ >= std::chrono::milliseconds(interval)) send_hello();
    return applied;
  }

  // Waits up to timeout_ms for a message, then polls (for tests and tools; the control loop uses poll()).
  bool poll_wait(int timeout_ms) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms));
    return poll();
  }

  std::uint64_t param_version() const { return version_; }
  std::uint64_t session() const { return session_; }
  std::uint64_t learner_session() const { return learner_session_; }
  bool connected() const { return acknowledged_; }  // has heard from a learner
  bool stop_requested() const { return stop_; }
  std::uint64_t episode() const { return episode_; }
  long long steps_since_version() const { return steps_since_version_; }
  std::uint64_t learner_backlog() const { return backlog_; }
  std::size_t pending_episodes() const { return pending_.size(); }
  const ActorStats& stats() const { return stats_; }
  const ActorConfig& config() const { return config_; }
  ActorCritic<T>& model() { return model_; }
  PolicyRunner<T>& runner() { return runner_; }

 private:
  bool over_backlog() const { return backlog_ + std::uint64_t(steps_since_version_) > std::uint64_t(config_.max_backlog); }

  struct Pending {
    std::uint64_t episode = 0;
    bool complete = false;
    std::vector<std::vector<std::uint8_t>> messages;
    std::size_t sent = 0;  // messages[0, sent) are queued to the current learner
  };

  void flush(bool end) {
    if (pending_.empty() || pending_.back().complete) {
      pending_.push_back(Pending{episode_, false, {}, 0});
      while (pending_.size() > config_.max_pending_episodes && pending_.size() > 1) {
        pending_.pop_front();
        ++stats_.pending_dropped;
      }
    }
    Pending& p = pending_.back();
    p.messages.emplace_back();
    encode(staging_, p.messages.back());
    staging_.count = 0;
    ++chunk_index_;
    if (end) {
      p.complete = true;
      ++episode_;
      chunk_index_ = 0;
      ++stats_.episodes_recorded;
    }
    send_pending();
  }

  // Sends the unsent chunks in order, stopping at the first that cannot be queued (no learner, or
  // its queue is full): they go out on a later call, so there are no gaps and no resend storms.
  // Nothing goes out before the current learner has acknowledged our hello.
  void send_pending() {
    if (!acknowledged_) return;
    for (Pending& p : pending_)
      while (p.sent < p.messages.size()) {
        zmq::message_t m(p.messages[p.sent].data(), p.messages[p.sent].size());
        if (!try_send(socket_, m)) {
          ++stats_.send_failures;
          return;
        }
        ++p.sent;
        ++stats_.messages_sent;
      }
  }
  // The learner has none of the pending episodes (it restarted, or does not know this connection).
  void mark_all_unsent() {
    for (Pending& p : pending_)
      if (p.sent > 0) {
        p.sent = 0;
        ++stats_.episodes_resent;
      }
  }

  void send_hello() {
    Hello h;
    h.actor_id = config_.actor_id;
    h.actor_session = session_;
    h.have_version = version_;
    h.param_session = param_session_;
    h.state_dim = std::uint32_t(spec_.state_dim);
    h.action_dim = std::uint32_t(action_dim_);
    h.cameras = spec_.cameras;
    h.param_dtype = dtype_of<T>();
    h.layout_hash = layout_hash_;
    encode(h, hello_bytes_);
    zmq::message_t m(hello_bytes_.data(), hello_bytes_.size());
    if (!try_send(socket_, m)) ++stats_.send_failures;
    last_hello_ = std::chrono::steady_clock::now();
  }

  void handle_ack(const Ack& a) {
    ++stats_.acks;
    if (a.actor_id != config_.actor_id) {
      ++stats_.messages_rejected;
      stats_.last_error = "ack for actor " + std::to_string(a.actor_id) + ", this is actor " + std::to_string(config_.actor_id);
      return;
    }
    if (a.status == AckStatus::stop) {
      stop_ = true;
      return;
    }
    if (a.status == AckStatus::rejected) {
      ++stats_.rejections;
      stats_.last_error = "learner rejected: " + a.text;
      return;
    }
    if (a.status == AckStatus::hello_required) {
      acknowledged_ = false;
      mark_all_unsent();
      send_hello();
      return;
    }
    if (a.learner_session != learner_session_) {
      if (learner_session_ != 0) {  // a new learner: it has none of our pending episodes
        ++stats_.learner_changes;
        mark_all_unsent();
      }
      learner_session_ = a.learner_session;
    }
    acknowledged_ = true;
    while (!pending_.empty() && pending_.front().complete && std::int64_t(pending_.front().episode) <= a.committed_episode) {
      pending_.pop_front();
      ++stats_.episodes_acknowledged;
    }
    send_pending();
  }

  bool apply_parameters(const zmq::message_t& m) {
    try {
      const ParamUpdate u = decode_parameters(m.data(), m.size());
      if (u.learner_session == param_session_ && u.version <= version_) {
        ++stats_.params_rejected;
        stats_.last_error = "parameters version " + std::to_string(u.version) + " is not newer than " + std::to_string(version_);
        return false;
      }
      apply_policy_update(u, model_.store, config_.groups);
      version_ = u.version;
      param_session_ = u.learner_session;
      steps_since_version_ = 0;
      backlog_ = u.backlog;
      ++stats_.params_applied;
      const std::uint64_t now = steady_ns();
      stats_.last_param_latency_ns = now > u.sent_ns ? now - u.sent_ns : 0;
      return true;
    } catch (const DecodeError& e) {
      ++stats_.messages_rejected;
      stats_.last_error = e.what();
    } catch (const std::invalid_argument& e) {
      ++stats_.params_rejected;
      stats_.last_error = e.what();
    }
    return false;
  }

  ActorConfig config_;
  ObservationSpec spec_;
  int action_dim_;
  ActorCritic<T> model_;
  PolicyRunner<T> runner_;
  zmq::context_t context_;
  zmq::socket_t socket_;
  std::uint64_t session_;
  std::uint64_t learner_session_ = 0;  // of the last ack
  std::uint64_t param_session_ = 0;    // of the parameters in use (0: the actor's initial ones)
  std::uint64_t version_ = 0;
  std::uint64_t layout_hash_ = 0;
  std::uint64_t episode_ = 0;
  std::uint32_t chunk_index_ = 0;
  long long steps_since_version_ = 0;
  std::uint64_t backlog_ = 0;  // of the newest parameters
  TransitionBatch staging_;
  std::deque<Pending> pending_;
  std::vector<std::uint8_t> hello_bytes_;
  std::chrono::steady_clock::time_point last_hello_{};
  bool acknowledged_ = false, stop_ = false;
  ActorStats stats_;
};

}  // namespace cider::fleet
