#pragma once
// The learner side of a fleet: receives transitions from N actors into the online and demo
// buffers (the OnlineTrainer's rules, episode by episode: see episode_staging.hpp), runs RLPD
// learner steps, and publishes the deployable parameters every `publish_every` learner steps
// with an increasing version number.
//
//   FleetLearner<float> fleet(config, rlpd);        // binds config.endpoint
//   while (...) { fleet.poll(0); if (!fleet.step()) fleet.poll(1); }
//
// Nothing here blocks on an actor: receiving is non-blocking, and a parameter update is dropped
// for an actor whose send queue is full (a slow actor gets the next one; its hello heartbeat
// says which version of which learner session it has, and it is sent the newest again if it is
// behind or acts with another session's parameters). Every rejected
// message is counted with its reason in stats().last_error and answered, where it has a sender,
// with a `rejected` ack naming the reason. An actor silent for actor_timeout_ms is forgotten and
// its partial episode dropped.
//
// save(dir) writes the learner, both buffers, the counters and each actor's last stored episode;
// a new learner process continues with resume(dir) before actors connect. With
// acknowledge_saved_only an episode is acknowledged only once a save holds it: a learner killed
// between saves loses nothing an actor was told is safe (the actors keep and resend the rest).

#include "cider/algo/learner_checkpoint.hpp"
#include "cider/core/fields_json.hpp"
#include "cider/fleet/episode_staging.hpp"
#include "cider/fleet/param_blob.hpp"
#include "cider/fleet/transport.hpp"

#include <algorithm>
#include <functional>
#include <map>
#include <memory>

namespace cider::fleet {

struct LearnerConfig {
  std::string endpoint = "tcp://127.0.0.1:5557";  // "tcp://127.0.0.1:*" picks a free port (see endpoint())
  long long publish_every = 10;                   // learner steps between parameter broadcasts
  long long learning_starts = 0;                  // policy transitions received before the first learner step
  double max_learner_steps_per_env_step = 0;      // > 0: step() waits for data beyond this ratio
  int actor_timeout_ms = 5000;
  Eigen::Index online_capacity = 200000;
  Eigen::Index demo_capacity = 100000;
  bool bootstrap_into_takeover = false;  // as TrainerConfig
  std::size_t max_message_bytes = 256u << 20;
  int send_hwm = 4;                      // queued messages per actor before updates to it are dropped
  long long max_episode_transitions = 100000;  // a longer episode is dropped (bounds the staging memory per actor)
  int max_messages_per_poll = 64;        // poll() returns after this many, so a flood of actors cannot starve learner steps
  // true: acknowledge an episode once save() holds it (actors keep up to max_pending_episodes
  // unacknowledged, so save at least that often); false: once it is stored.
  bool acknowledge_saved_only = false;
  CurveConfig curve;
  std::vector<std::string> groups = default_policy_groups();
};

struct LearnerStats {
  long long messages = 0;
  long long rejected = 0;              // every message refused, for whatever reason
  long long decode_errors = 0;         // of which: malformed (header, sizes, values)
  long long spec_mismatches = 0;       // of which: well-formed but not this learner's spec, layout or limits
  long long unregistered = 0;          // of which: transitions from a connection that said no hello
  long long hellos = 0;
  long long actors_joined = 0;         // new actor sessions
  long long actors_timed_out = 0;
  long long episodes = 0;              // committed
  long long env_steps = 0;             // committed online transitions
  long long received_steps = 0;        // policy transitions received in accepted chunks (staged or committed; resends count again)
  long long demo_transitions = 0;      // committed into the demo buffer (demonstrations + interventions)
  long long interventions = 0;
  long long duplicate_chunks = 0;      // resent chunks of already committed episodes (ignored)
  long long chunk_gaps = 0;            // chunks that did not continue the staged episode
  long long dropped_episodes = 0;      // partial episodes dropped (actor restarted, timed out, gap)
  long long dropped_transitions = 0;
  long long learner_steps = 0;
  std::uint64_t version = 0;           // newest published parameter version
  long long param_sends = 0;
  long long param_sends_dropped = 0;   // actor's queue full or actor gone
  long long zap_denied = 0;
  std::string last_error;
};

// What a learner's checkpoint holds beside the learner and its buffers (meta "fleet"): the
// counters and each actor's last stored episode.
struct FleetCheckpointMeta {
  struct Actor {
    std::uint32_t actor = 0;
    std::uint64_t session = 0;
    std::int64_t committed_episode = -1;

    template <class Self, class Visit>  // core/config_fields.hpp
    static void fields(Self& a, Visit& v) {
      v.value("actor", a.actor);
      v.value("session", a.session);
      v.value("committed_episode", a.committed_episode);
    }
  };
  std::vector<Actor> actors;
  long long episodes = 0, env_steps = 0, demo_transitions = 0, interventions = 0, learner_steps = 0;
  std::uint64_t version = 0;

  template <class Self, class Visit>
  static void fields(Self& m, Visit& v) {
    v.value("actors", m.actors);
    v.value("episodes", m.episodes);
    v.value("env_steps", m.env_steps);
    v.value("demo_transitions", m.demo_transitions);
    v.value("interventions", m.interventions);
    v.value("learner_steps", m.learner_steps);
    v.value("version", m.version);
  }
};

template <class T>
class FleetLearner {
 public:
  using AfterLearnerStep = std::function<void()>;

  // Stores into buffers of its own (config.online_capacity, config.demo_capacity).
  FleetLearner(LearnerConfig config, Rlpd<T>& learner) : FleetLearner(std::move(config), learner, nullptr, nullptr) {}
  // Stores into the caller's buffers (e.g. an OnlineTrainer's; not owned, same spec as the learner);
  // the config's capacities are not used.
  FleetLearner(LearnerConfig config, Rlpd<T>& learner, ReplayBuffer& online, ReplayBuffer& demo)
      : FleetLearner(std::move(config), learner, &online, &demo) {}

 private:
  FleetLearner(LearnerConfig config, Rlpd<T>& learner, ReplayBuffer* online, ReplayBuffer* demo)
      : config_(std::move(config)),
        learner_(learner),
        spec_(learner.model().spec()),
        action_dim_(learner.model().action_dim()),
        own_online_(online ? nullptr : std::make_unique<ReplayBuffer>(spec_, action_dim_, config_.online_capacity)),
        own_demo_(demo ? nullptr : std::make_unique<ReplayBuffer>(spec_, action_dim_, config_.demo_capacity)),
        online_(online ? *online : *own_online_),
        demo_(demo ? *demo : *own_demo_),
        context_(1),
        session_(random_session()) {
    for (const ReplayBuffer* b : {&online_, &demo_})
      if (b->action_dim() != action_dim_ || b->spec().state_dim != spec_.state_dim || b->spec().cameras.size() != spec_.cameras.size())
        throw std::invalid_argument("FleetLearner: a buffer's observation spec or action size differs from the learner's");
    if (config_.publish_every < 1) throw std::invalid_argument("FleetLearner: publish_every must be at least 1");
    if (config_.max_messages_per_poll < 1) throw std::invalid_argument("FleetLearner: max_messages_per_poll must be at least 1");
    if (config_.send_hwm < 1) throw std::invalid_argument("FleetLearner: send_hwm must be at least 1");
    if (config_.actor_timeout_ms < 1) throw std::invalid_argument("FleetLearner: actor_timeout_ms must be at least 1");
    if (config_.max_episode_transitions < 1) throw std::invalid_argument("FleetLearner: max_episode_transitions must be at least 1");
    if (!(config_.max_learner_steps_per_env_step >= 0)) throw std::invalid_argument("FleetLearner: max_learner_steps_per_env_step must be >= 0");
    layout_ = policy_layout(learner_.model().store, config_.groups);
    layout_hash_ = parameter_layout_hash(layout_, dtype_of<T>());
    if (config_.curve.enabled()) {
      if (!curve_available()) throw std::runtime_error("FleetLearner: CurveZMQ requested, but this libzmq has no CURVE support");
      if (config_.curve.authorized_keys_file.empty())
        throw std::invalid_argument("FleetLearner: CurveZMQ needs curve.authorized_keys_file (the actors' public keys)");
      zap_ = std::make_unique<ZapAuthenticator>(context_, read_authorized_keys(config_.curve.authorized_keys_file));
    }
    socket_ = zmq::socket_t(context_, zmq::socket_type::router);
    socket_.set(zmq::sockopt::linger, 0);
    socket_.set(zmq::sockopt::router_mandatory, 1);  // full queue or unknown peer: an error we count, not a silent drop
    socket_.set(zmq::sockopt::router_handover, 1);   // a reconnecting actor takes over its identity
    socket_.set(zmq::sockopt::sndhwm, config_.send_hwm);
    socket_.set(zmq::sockopt::maxmsgsize, std::int64_t(config_.max_message_bytes));
    if (zap_) {
      socket_.set(zmq::sockopt::curve_server, 1);
      socket_.set(zmq::sockopt::curve_secretkey, read_curve_key(config_.curve.secret_key_file));
      socket_.set(zmq::sockopt::zap_domain, std::string("cider-fleet"));
    }
    try {
      socket_.bind(config_.endpoint);
    } catch (const zmq::error_t& e) {
      throw std::runtime_error("FleetLearner: cannot bind '" + config_.endpoint + "': " + e.what());
    }
    endpoint_ = socket_.get(zmq::sockopt::last_endpoint);
  }

 public:

  // Handles the waiting messages (at most max_messages_per_poll), waiting up to timeout_ms for the
  // first. Returns the number handled.
  int poll(int timeout_ms = 0) {
    if (timeout_ms > 0) {
      zmq::pollitem_t items[2] = {{socket_.handle(), 0, ZMQ_POLLIN, 0}, {zap_ ? zap_->socket().handle() : nullptr, 0, ZMQ_POLLIN, 0}};
      zmq::poll(items, zap_ ? 2 : 1, std::chrono::milliseconds(timeout_ms));
    }
    if (zap_) {
      zap_->poll();
      stats_.zap_denied = zap_->denied();
    }
    int handled = 0;
    zmq::message_t id, body;
    while (handled < config_.max_messages_per_poll && try_recv(socket_, id)) {
      if (!id.more()) continue;  // cannot happen on a ROUTER; ignore
      if (!socket_.recv(body, zmq::recv_flags::none)) break;
      const int extra = discard_more(socket_);
      ++stats_.messages;
      ++handled;
      const std::string routing(static_cast<const char*>(id.data()), id.size());
      if (extra > 0) {
        reject(routing, nullptr, "a message has " + std::to_string(extra + 1) + " frames, expected 1", stats_.decode_errors);
        continue;
      }
      handle(routing, body);
    }
    expire_silent_actors();
    return handled;
  }

  // One learner step if there is data and the ratio allows it; publishes every publish_every
  // steps, and also when the ratio stops it with steps not yet published (so that paced actors,
  // waiting for news, learn that the learner has caught up).
  bool step() {
    if (!can_step()) {
      if (has_data() && stats_.learner_steps != published_steps_ && backlog() == 0) publish();
      return false;
    }
    stats_last_ = learner_.step(online_, demo_);
    ++stats_.learner_steps;
    if (after_step_) after_step_();
    if (stats_.learner_steps % config_.publish_every == 0) publish();
    return true;
  }
  // Learner steps owed to max_learner_steps_per_env_step at the policy transitions received so
  // far (staged or stored; 0 without a ratio).
  std::uint64_t backlog() const {
    if (config_.max_learner_steps_per_env_step <= 0) return 0;
    const double owed = std::ceil(config_.max_learner_steps_per_env_step * double(stats_.received_steps)) - double(stats_.learner_steps);
    return owed > 0 ? std::uint64_t(owed) : 0;
  }
  // A learner step may run: some data is stored (as in OnlineTrainer, symmetric sampling fills the
  // batch from whichever buffer has data), more than learning_starts policy transitions have been
  // received, and the ratio allows it. The ratio counts received transitions, also those of
  // episodes still staged: an actor paced in mid-episode would otherwise wait for a learner that
  // waits for its episode to end.
  bool can_step() const {
    if (!has_data() || stats_.received_steps <= config_.learning_starts) return false;
    return config_.max_learner_steps_per_env_step <= 0 ||
           double(stats_.learner_steps) < config_.max_learner_steps_per_env_step * double(stats_.received_steps);
  }
  bool has_data() const { return !(online_.empty() && demo_.empty()); }

  // Sends the current parameters to every live actor under a new version number.
  void publish() {
    ++stats_.version;
    published_steps_ = stats_.learner_steps;
    encode_current();
    for (auto& [actor, rec] : actors_)
      if (rec.live) send_params(rec);
  }

  // Tells every live actor that the run is over.
  void broadcast_stop() {
    for (auto& [actor, rec] : actors_)
      if (rec.live) send_ack(rec.routing, actor, AckStatus::stop, "");
  }

  // Writes the learner (parameters, optimisers, generator), both buffers, the counters and each
  // actor's last stored episode to dir (transactional). Episodes still being received are not
  // saved: their actors have not been told they are stored.
  void save(const std::string& dir) {
    CheckpointWriter w(dir);
    save_learner_and_buffers(w, learner_, online_, demo_);
    FleetCheckpointMeta meta{{}, stats_.episodes, stats_.env_steps, stats_.demo_transitions, stats_.interventions, stats_.learner_steps,
                             stats_.version};
    for (const auto& [id, rec] : actors_) meta.actors.push_back({id, rec.session, rec.last_committed});
    w.meta()["fleet"] = write_fields(meta);
    w.commit();
    for (auto& [id, rec] : actors_) {
      rec.saved_committed = rec.last_committed;
      if (rec.live && config_.acknowledge_saved_only) send_ack(rec.routing, id, AckStatus::ok, "", rec.saved_committed);
    }
  }

  // Continues from a save() of a learner with the same network and buffer capacities; call it
  // before any actor connects. All-or-nothing: on error nothing changes.
  void resume(const std::string& dir) {
    const CheckpointReader r(dir);
    CheckpointRestore restore(r);
    stage_restore_learner_and_buffers(r, restore, learner_, online_, demo_);
    const std::string where = "fleet checkpoint " + dir + ": meta.fleet";
    FleetCheckpointMeta counts;
    read_record(json_member(r.meta(), "fleet", "fleet checkpoint " + dir + ": meta"), where, counts);
    if (counts.episodes < 0 || counts.env_steps < 0 || counts.demo_transitions < 0 || counts.interventions < 0 || counts.learner_steps < 0)
      throw CheckpointError(where + ": a negative counter");
    std::map<std::uint32_t, ActorRecord> actors;
    for (const FleetCheckpointMeta::Actor& a : counts.actors) {
      const std::uint32_t id = a.actor;
      ActorRecord rec;
      rec.session = a.session;
      rec.last_committed = a.committed_episode;
      if (rec.last_committed < -1) throw CheckpointError(where + ".actors: committed_episode below -1 for actor " + std::to_string(id));
      rec.saved_committed = rec.last_committed;
      if (!actors.emplace(id, std::move(rec)).second) throw CheckpointError(where + ".actors: actor " + std::to_string(id) + " listed twice");
    }
    restore.on_commit([this, counts, actors] {
      actors_ = actors;
      stats_.episodes = counts.episodes;
      stats_.env_steps = counts.env_steps;
      stats_.received_steps = counts.env_steps;  // staged transitions were not saved; their actors resend them
      stats_.demo_transitions = counts.demo_transitions;
      stats_.interventions = counts.interventions;
      stats_.learner_steps = counts.learner_steps;
      stats_.version = counts.version;
      published_steps_ = -1;
    });
    restore.commit();
  }

  void set_after_learner_step(AfterLearnerStep f) { after_step_ = std::move(f); }
  const std::string& endpoint() const { return endpoint_; }  // the bound address (the port chosen for "*")
  std::uint64_t session() const { return session_; }
  const LearnerStats& stats() const { return stats_; }
  const RlpdStats& last_step_stats() const { return stats_last_; }
  ReplayBuffer& online() { return online_; }
  ReplayBuffer& demo() { return demo_; }
  Rlpd<T>& learner() { return learner_; }
  int live_actors() const {
    int n = 0;
    for (const auto& [a, rec] : actors_) n += rec.live;
    return n;
  }
  // The parameter version an actor reported in its last hello (-1: unknown actor).
  long long actor_version(std::uint32_t actor) const {
    const auto it = actors_.find(actor);
    return it == actors_.end() ? -1 : (long long)it->second.reported_version;
  }
  // Parameter sends to this actor dropped because its queue was full or it was gone.
  long long sends_dropped(std::uint32_t actor) const {
    const auto it = actors_.find(actor);
    return it == actors_.end() ? 0 : it->second.sends_dropped;
  }
  // Online transitions (env steps) of this actor's episodes committed since this learner started
  // (stats().env_steps counts them for all actors); 0 for an unknown actor. Not kept by save().
  long long committed_env_steps(std::uint32_t actor) const {
    const auto it = actors_.find(actor);
    return it == actors_.end() ? 0 : it->second.committed_env_steps;
  }
  // The newest parameter version this actor acted with in a chunk this learner accepted (0: none yet).
  std::uint64_t acted_version(std::uint32_t actor) const {
    const auto it = actors_.find(actor);
    return it == actors_.end() ? 0 : it->second.acted_version;
  }
  // The actors that have said hello to this learner, in increasing id.
  std::vector<std::uint32_t> actor_ids() const {
    std::vector<std::uint32_t> ids;
    for (const auto& [id, rec] : actors_) ids.push_back(id);
    return ids;
  }
  long long staged_transitions(std::uint32_t actor) const {
    const auto it = actors_.find(actor);
    return it == actors_.end() ? 0 : it->second.staging.staged_transitions();
  }

 private:
  struct ActorRecord {
    std::string routing;
    std::uint64_t session = 0;
    bool live = false;
    std::chrono::steady_clock::time_point last_seen;
    EpisodeStaging staging;
    std::int64_t last_committed = -1;  // of this session
    std::int64_t saved_committed = -1;  // the last one a save() holds
    std::uint64_t reported_version = 0;
    long long sends_dropped = 0;
    long long committed_env_steps = 0;  // online transitions of the episodes committed by this process
    std::uint64_t acted_version = 0;    // the newest parameter version of its accepted chunks
  };

  void handle(const std::string& routing, const zmq::message_t& body) {
    Kind kind;
    try {
      kind = peek_kind(body.data(), body.size());
    } catch (const DecodeError& e) {
      reject(routing, nullptr, e.what(), stats_.decode_errors);
      return;
    }
    if (kind == Kind::hello) {
      Hello h;
      try {
        h = decode_hello(body.data(), body.size());
      } catch (const DecodeError& e) {
        reject(routing, nullptr, e.what(), stats_.decode_errors);
        return;
      }
      on_hello(routing, h);
    } else if (kind == Kind::transitions) {
      TransitionBatch b;
      try {
        b = decode_transitions(body.data(), body.size());
      } catch (const DecodeError& e) {
        reject(routing, nullptr, e.what(), stats_.decode_errors);
        return;
      }
      on_transitions(routing, std::move(b));
    } else {
      reject(routing, nullptr, std::string("a learner does not accept ") + kind_name(std::uint16_t(kind)) + " messages",
             stats_.decode_errors);
    }
  }

  void on_hello(const std::string& routing, const Hello& h) {
    ++stats_.hellos;
    std::string why;
    if (h.state_dim != std::uint32_t(spec_.state_dim) || h.action_dim != std::uint32_t(action_dim_) ||
        h.cameras.size() != spec_.cameras.size()) {
      why = "spec mismatch: actor has state_dim " + std::to_string(h.state_dim) + ", action_dim " + std::to_string(h.action_dim) +
            ", " + std::to_string(h.cameras.size()) + " cameras; learner has " + std::to_string(spec_.state_dim) + ", " +
            std::to_string(action_dim_) + ", " + std::to_string(spec_.cameras.size());
    } else {
      for (std::size_t c = 0; c < h.cameras.size() && why.empty(); ++c)
        if (h.cameras[c].pixels() != spec_.cameras[c].pixels() || h.cameras[c].channels != spec_.cameras[c].channels)
          why = "spec mismatch: camera " + std::to_string(c) + " shape differs";
    }
    if (why.empty() && (h.param_dtype != dtype_of<T>() || h.layout_hash != layout_hash_))
      why = std::string("parameter layout mismatch: actor expects ") + dtype_name(std::uint8_t(h.param_dtype)) +
            " parameters with layout hash " + std::to_string(h.layout_hash) + ", learner publishes " +
            dtype_name(std::uint8_t(dtype_of<T>())) + " with " + std::to_string(layout_hash_) +
            " (same network config and policy groups needed)";
    if (!why.empty()) {
      reject(routing, &h.actor_id, why, stats_.spec_mismatches);
      return;
    }
    ActorRecord& rec = actors_[h.actor_id];
    const bool new_session = rec.session != h.actor_session;  // sessions are never 0
    if (new_session) {
      rec.staging.drop();  // the old process's partial episode
      sync_drop_counts();
      rec.session = h.actor_session;
      rec.last_committed = -1;
      rec.saved_committed = -1;
      ++stats_.actors_joined;
    }
    const bool fresh = new_session || !rec.live || rec.routing != routing;
    rec.routing = routing;
    rec.live = true;
    rec.last_seen = std::chrono::steady_clock::now();
    rec.reported_version = h.have_version;
    send_ack(routing, h.actor_id, AckStatus::ok, "", acknowledged(rec));
    // A version number means something only within the session that published it: an actor
    // acting with another learner's parameters (this one restarted) is sent ours whatever its number.
    if (fresh || h.param_session != session_ || h.have_version < stats_.version) {
      if (bytes_version_ != stats_.version || params_bytes_.empty()) encode_current();
      send_params(rec);
    }
  }

  void on_transitions(const std::string& routing, TransitionBatch&& b) {
    const auto it = actors_.find(b.actor_id);
    if (it == actors_.end() || !it->second.live || it->second.routing != routing || it->second.session != b.actor_session) {
      ++stats_.rejected;
      ++stats_.unregistered;
      stats_.last_error = "transitions from actor " + std::to_string(b.actor_id) + " on a connection that did not say hello";
      send_ack(routing, b.actor_id, AckStatus::hello_required, stats_.last_error);
      return;
    }
    ActorRecord& rec = it->second;
    rec.last_seen = std::chrono::steady_clock::now();
    try {
      check_against_spec(b, spec_, action_dim_);
    } catch (const std::invalid_argument& e) {
      reject(routing, &b.actor_id, e.what(), stats_.spec_mismatches);
      return;
    }
    const std::uint32_t actor = b.actor_id;
    const std::uint64_t acted_with = b.param_version;
    long long policy_steps = 0;
    for (std::uint32_t i = 0; i < b.count; ++i) policy_steps += !(b.flag[i] & flags::demonstration);
    const EpisodeStaging::Outcome outcome = rec.staging.accept(std::move(b), rec.last_committed, config_.max_episode_transitions);
    if (outcome == EpisodeStaging::Outcome::staged || outcome == EpisodeStaging::Outcome::complete) {
      stats_.received_steps += policy_steps;
      rec.acted_version = std::max(rec.acted_version, acted_with);
    }
    switch (outcome) {
      case EpisodeStaging::Outcome::staged:
        break;
      case EpisodeStaging::Outcome::duplicate:
        ++stats_.duplicate_chunks;
        send_ack(routing, actor, AckStatus::ok, "", acknowledged(rec));
        break;
      case EpisodeStaging::Outcome::gap:
        ++stats_.chunk_gaps;
        break;
      case EpisodeStaging::Outcome::too_long:
        reject(routing, &actor, "episode longer than max_episode_transitions (" + std::to_string(config_.max_episode_transitions) +
                                    "): dropped", stats_.spec_mismatches);
        break;
      case EpisodeStaging::Outcome::complete: {
        const std::uint64_t episode = rec.staging.episode();
        const CommitCounts c = commit_episode(rec.staging.take(), online_, demo_, config_.bootstrap_into_takeover, obs_, next_obs_);
        rec.last_committed = std::int64_t(episode);
        rec.committed_env_steps += c.online;
        ++stats_.episodes;
        stats_.env_steps += c.online;
        stats_.demo_transitions += c.demo;
        stats_.interventions += c.interventions;
        send_ack(routing, actor, AckStatus::ok, "", acknowledged(rec));
        break;
      }
    }
    sync_drop_counts();
  }

  std::int64_t acknowledged(const ActorRecord& rec) const { return config_.acknowledge_saved_only ? rec.saved_committed : rec.last_committed; }

  void expire_silent_actors() {
    const auto now = std::chrono::steady_clock::now();
    for (auto& [actor, rec] : actors_)
      if (rec.live && now - rec.last_seen > std::chrono::milliseconds(config_.actor_timeout_ms)) {
        rec.live = false;
        rec.staging.drop();
        ++stats_.actors_timed_out;
      }
    sync_drop_counts();
  }

  void sync_drop_counts() {
    long long e = 0, t = 0;
    for (const auto& [a, rec] : actors_) {
      e += rec.staging.dropped_episodes();
      t += rec.staging.dropped_transitions();
    }
    stats_.dropped_episodes = e;
    stats_.dropped_transitions = t;
  }

  void reject(const std::string& routing, const std::uint32_t* actor, const std::string& why, long long& counter) {
    ++stats_.rejected;
    ++counter;
    stats_.last_error = why;
    send_ack(routing, actor ? *actor : 0, AckStatus::rejected, why);
  }

  void send_ack(const std::string& routing, std::uint32_t actor, AckStatus status, const std::string& text, std::int64_t committed = -1) {
    Ack a;
    a.learner_session = session_;
    a.actor_id = actor;
    a.status = status;
    a.committed_episode = committed;
    a.latest_version = stats_.version;
    a.text = text;
    encode(a, ack_bytes_);
    zmq::message_t id(routing.data(), routing.size()), body(ack_bytes_.data(), ack_bytes_.size());
    if (try_send(socket_, id, true)) try_send(socket_, body);
  }

  void encode_current() {
    pack_policy(learner_.model().store, config_.groups, blob_);
    ParamUpdate u;
    u.learner_session = session_;
    u.version = stats_.version;
    u.learner_steps = std::uint64_t(stats_.learner_steps);
    u.dtype = dtype_of<T>();
    u.groups = layout_;
    u.sent_ns = steady_ns();
    u.backlog = backlog();
    encode_parameters(u, blob_.data(), blob_.size() * sizeof(T), params_bytes_);
    bytes_version_ = stats_.version;
  }

  void send_params(ActorRecord& rec) {
    zmq::message_t id(rec.routing.data(), rec.routing.size());
    if (!try_send(socket_, id, true)) {
      ++stats_.param_sends_dropped;
      ++rec.sends_dropped;
      return;
    }
    // Refresh the send time: the latency measured at the actor is transport only.
    const std::uint64_t now = steady_ns();
    std::memcpy(params_bytes_.data() + kHeaderBytes + 24, &now, 8);
    zmq::message_t body(params_bytes_.data(), params_bytes_.size());
    if (try_send(socket_, body)) {
      ++stats_.param_sends;
    } else {
      ++stats_.param_sends_dropped;
      ++rec.sends_dropped;
    }
  }

  LearnerConfig config_;
  Rlpd<T>& learner_;
  ObservationSpec spec_;
  int action_dim_;
  std::unique_ptr<ReplayBuffer> own_online_, own_demo_;
  ReplayBuffer& online_;
  ReplayBuffer& demo_;
  zmq::context_t context_;
  std::unique_ptr<ZapAuthenticator> zap_;
  zmq::socket_t socket_;
  std::string endpoint_;
  std::uint64_t session_;
  std::vector<GroupLayout> layout_;
  std::uint64_t layout_hash_ = 0;
  std::map<std::uint32_t, ActorRecord> actors_;
  std::vector<T> blob_;
  std::vector<std::uint8_t> params_bytes_, ack_bytes_;
  std::uint64_t bytes_version_ = ~std::uint64_t{0};
  Observation obs_, next_obs_;
  LearnerStats stats_;
  RlpdStats stats_last_;
  AfterLearnerStep after_step_;
  long long published_steps_ = -1;  // learner steps at the last publish
};

}  // namespace cider::fleet
