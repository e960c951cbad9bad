// The fleet's message format: a round trip of every kind, the decoder's rejections (each names
// its field), a fuzz run over random bytes and mutated valid messages, and the learner's episode
// staging rules (no zmq here; see test_fleet_loopback.cpp for the sockets).
#include <doctest/doctest.h>

#include "cider/fleet/episode_staging.hpp"
#include "cider/fleet/messages.hpp"
#include "cider/fleet/param_blob.hpp"

#include <random>

using namespace cider;
using namespace cider::fleet;

namespace {

ObservationSpec spec_with_camera() { return ObservationSpec{5, {CameraSpec{"wrist", 1, 4, 3}}}; }

// A chunk of `n` transitions with distinct values; the last ends the episode if `end`.
TransitionBatch make_batch(std::uint32_t n, bool end, std::uint64_t episode = 7, std::uint32_t chunk = 0,
                           const ObservationSpec& spec = spec_with_camera(), int actions = 2) {
  TransitionBatch b;
  b.reserve_for(spec, actions, n);
  b.actor_id = 3;
  b.actor_session = 0xabcdef;
  b.episode_id = episode;
  b.chunk_index = chunk;
  b.param_version = 11;
  b.count = n;
  for (std::size_t i = 0; i < b.state.size(); ++i) b.state[i] = float(i) * 0.5f, b.next_state[i] = float(i) * 0.25f;
  for (std::size_t i = 0; i < b.action.size(); ++i) b.action[i] = float(i % 7) / 7.f - 0.5f;
  for (std::uint32_t i = 0; i < n; ++i) b.reward[i] = float(i), b.flag[i] = 0;
  for (std::size_t c = 0; c < b.image.size(); ++c)
    for (std::size_t i = 0; i < b.image[c].size(); ++i) b.image[c][i] = std::uint8_t(i), b.next_image[c][i] = std::uint8_t(255 - i);
  b.flag[0] = flags::intervened;
  if (end) b.flag[n - 1] = flags::terminated | flags::episode_end;
  return b;
}

std::vector<std::uint8_t> bytes_of(const TransitionBatch& b) {
  std::vector<std::uint8_t> out;
  encode(b, out);
  return out;
}

std::string decode_error(const std::vector<std::uint8_t>& m, Kind kind) {
  try {
    switch (kind) {
      case Kind::hello: decode_hello(m.data(), m.size()); break;
      case Kind::ack: decode_ack(m.data(), m.size()); break;
      case Kind::transitions: decode_transitions(m.data(), m.size()); break;
      case Kind::parameters: decode_parameters(m.data(), m.size()); break;
    }
  } catch (const DecodeError& e) {
    return e.what();
  }
  return "(decoded)";
}

bool has(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

template <class V>
void poke(std::vector<std::uint8_t>& m, std::size_t at, V v) {
  std::memcpy(m.data() + at, &v, sizeof v);
}

struct Policy {
  ParamStore<float> store;
  explicit Policy(int extra = 0) {
    store.add(groups::encoder, "w", 4, 3 + extra);
    store.add(groups::actor, "w", 2, 5);
    store.add(groups::critic, "w", 9, 9);  // not part of the deployable blob
    float x = 0.1f;
    for (int g = 0; g < store.num_groups(); ++g)
      for (Eigen::Index i = 0; i < store.values(g).size(); ++i) store.values(g)(i) = (x += 0.37f);
  }
};

std::vector<std::uint8_t> params_message(const Policy& p, std::uint64_t version = 5) {
  std::vector<float> blob;
  pack_policy(p.store, default_policy_groups(), blob);
  ParamUpdate u;
  u.learner_session = 99;
  u.version = version;
  u.learner_steps = 50;
  u.sent_ns = 1234;
  u.backlog = 3;
  u.groups = policy_layout(p.store, default_policy_groups());
  std::vector<std::uint8_t> out;
  encode_parameters(u, blob.data(), blob.size() * 4, out);
  return out;
}

}  // namespace

TEST_CASE("every message kind survives a round trip") {
  SUBCASE("hello") {
    Hello h;
    h.actor_id = 4;
    h.actor_session = 0x1122334455667788ULL;
    h.have_version = 17;
    h.param_session = 0x0102030405060708ULL;
    h.state_dim = 48;
    h.action_dim = 6;
    h.cameras = {CameraSpec{"a", 1, 64, 64}, CameraSpec{"b", 3, 8, 9}};
    h.param_dtype = Dtype::f64;
    h.layout_hash = 0xdeadbeef;
    std::vector<std::uint8_t> m;
    encode(h, m);
    CHECK(peek_kind(m.data(), m.size()) == Kind::hello);
    const Hello d = decode_hello(m.data(), m.size());
    CHECK(d.actor_id == 4);
    CHECK(d.actor_session == h.actor_session);
    CHECK(d.have_version == 17);
    CHECK(d.param_session == h.param_session);
    CHECK(d.state_dim == 48);
    CHECK(d.action_dim == 6);
    REQUIRE(d.cameras.size() == 2);
    CHECK(d.cameras[1].channels == 3);
    CHECK(d.cameras[1].height == 8);
    CHECK(d.cameras[1].width == 9);
    CHECK(d.param_dtype == Dtype::f64);
    CHECK(d.layout_hash == 0xdeadbeef);
  }
  SUBCASE("ack") {
    Ack a;
    a.learner_session = 77;
    a.actor_id = 2;
    a.status = AckStatus::rejected;
    a.committed_episode = 41;
    a.latest_version = 9;
    a.text = "spec mismatch: because";
    std::vector<std::uint8_t> m;
    encode(a, m);
    const Ack d = decode_ack(m.data(), m.size());
    CHECK(d.learner_session == 77);
    CHECK(d.actor_id == 2);
    CHECK(d.status == AckStatus::rejected);
    CHECK(d.committed_episode == 41);
    CHECK(d.latest_version == 9);
    CHECK(d.text == a.text);
  }
  SUBCASE("transitions") {
    const TransitionBatch b = make_batch(6, true);
    const std::vector<std::uint8_t> m = bytes_of(b);
    const TransitionBatch d = decode_transitions(m.data(), m.size());
    CHECK(d.actor_id == b.actor_id);
    CHECK(d.actor_session == b.actor_session);
    CHECK(d.episode_id == 7);
    CHECK(d.param_version == 11);
    CHECK(d.count == 6);
    CHECK(d.state == b.state);
    CHECK(d.next_state == b.next_state);
    CHECK(d.action == b.action);
    CHECK(d.reward == b.reward);
    CHECK(d.flag == b.flag);
    CHECK(d.image == b.image);
    CHECK(d.next_image == b.next_image);
    CHECK(d.ends_episode());
  }
  SUBCASE("parameters") {
    const Policy from;
    Policy to;
    for (int g = 0; g < to.store.num_groups(); ++g) to.store.values(g).setZero();
    const std::vector<std::uint8_t> m = params_message(from);
    const ParamUpdate u = decode_parameters(m.data(), m.size());
    CHECK(u.version == 5);
    CHECK(u.learner_steps == 50);
    CHECK(u.sent_ns == 1234);
    CHECK(u.backlog == 3);
    REQUIRE(u.groups.size() == 2);
    CHECK(u.groups[0].name == "encoder");
    CHECK(u.groups[0].count == 12);
    apply_policy_update(u, to.store, default_policy_groups());
    for (const std::string& g : default_policy_groups())
      CHECK(to.store.values(to.store.require_group(g)) == from.store.values(from.store.require_group(g)));
    CHECK(to.store.values(to.store.require_group(groups::critic)).isZero());  // only the deployable groups travel
  }
}

TEST_CASE("the decoder rejects bad headers with an error naming the field") {
  const std::vector<std::uint8_t> good = bytes_of(make_batch(3, true));
  auto m = good;
  poke(m, 0, std::uint32_t(0x12345678));
  CHECK(has(decode_error(m, Kind::transitions), "header.magic"));
  m = good;
  poke(m, 4, std::uint16_t(kSchemaVersion + 1));
  CHECK(has(decode_error(m, Kind::transitions), "schema " + std::to_string(kSchemaVersion + 1)));
  m = good;
  poke(m, 6, std::uint16_t(Kind::hello));
  CHECK(has(decode_error(m, Kind::transitions), "expected transitions, found hello"));
  m = good;
  poke(m, 8, std::uint8_t(Dtype::f64));
  CHECK(has(decode_error(m, Kind::transitions), "header.dtype"));
  m = good;
  poke(m, 9, std::uint8_t(1));
  CHECK(has(decode_error(m, Kind::transitions), "reserved8"));
  m = good;
  m.pop_back();
  CHECK(has(decode_error(m, Kind::transitions), "header.body_bytes"));
  m = good;
  m.push_back(0);
  CHECK(has(decode_error(m, Kind::transitions), "header.body_bytes"));
  m.assign(good.begin(), good.begin() + 10);
  CHECK(has(decode_error(m, Kind::transitions), "truncated"));
  m.clear();
  CHECK(has(decode_error(m, Kind::parameters), "truncated"));
  // A truncated message with a consistent header: body_bytes rewritten to match.
  m.assign(good.begin(), good.end() - 5);
  poke(m, 12, std::uint32_t(m.size() - kHeaderBytes));
  CHECK(has(decode_error(m, Kind::transitions), "bytes expected"));
}

TEST_CASE("the transition decoder checks sizes, values and flags") {
  // Body offsets: actor_id 16, chunk 20, session 24, episode 32, version 40, count 48, state_dim 52,
  // action_dim 56, num_cameras 60, pixels 64; arrays from 68.
  const TransitionBatch b = make_batch(3, true);
  const std::vector<std::uint8_t> good = bytes_of(b);
  auto m = good;
  poke(m, 48, std::uint32_t(0));
  CHECK(has(decode_error(m, Kind::transitions), "count: expected a value in [1"));
  m = good;
  poke(m, 48, std::uint32_t(4));
  CHECK(has(decode_error(m, Kind::transitions), "arrays: count 4"));
  m = good;
  poke(m, 52, std::uint32_t(0xffffffff));
  CHECK(has(decode_error(m, Kind::transitions), "state_dim"));
  m = good;
  poke(m, 60, std::uint32_t(1000));
  CHECK(has(decode_error(m, Kind::transitions), "num_cameras"));
  m = good;
  poke(m, 64, std::uint32_t(0x7fffffff));
  CHECK(has(decode_error(m, Kind::transitions), "camera.pixels"));
  const std::size_t arrays = 68, sd = b.state_dim, ad = b.action_dim, n = b.count;
  const std::size_t reward_at = arrays + 4 * (2 * n * sd + n * ad), flags_at = reward_at + 4 * n;
  m = good;
  poke(m, arrays + 4, std::numeric_limits<float>::quiet_NaN());
  CHECK(has(decode_error(m, Kind::transitions), "state: element 1 is NaN"));
  m = good;
  poke(m, reward_at + 4, std::numeric_limits<float>::infinity());
  CHECK(has(decode_error(m, Kind::transitions), "reward: element 1"));
  m = good;
  poke(m, arrays + 4 * 2 * n * sd, 1.5f);
  CHECK(has(decode_error(m, Kind::transitions), "outside [-1, 1]"));
  m = good;
  poke(m, flags_at + 1, std::uint8_t(64));
  CHECK(has(decode_error(m, Kind::transitions), "unknown bits"));
  m = good;
  poke(m, flags_at, std::uint8_t(flags::episode_end | flags::truncated));
  CHECK(has(decode_error(m, Kind::transitions), "episode_end before the last"));
  m = good;
  poke(m, flags_at + 2, std::uint8_t(flags::terminated));
  CHECK(has(decode_error(m, Kind::transitions), "without episode_end"));
  m = good;
  poke(m, flags_at + 2, std::uint8_t(flags::episode_end));
  CHECK(has(decode_error(m, Kind::transitions), "episode_end without"));
  m = good;
  poke(m, flags_at + 1, std::uint8_t(flags::demonstration));
  CHECK(has(decode_error(m, Kind::transitions), "mixed"));
}

TEST_CASE("the parameter decoder checks groups, sizes and the hash, and a mismatched layout is never applied") {
  const Policy p;
  const std::vector<std::uint8_t> good = params_message(p);
  auto m = good;
  m.back() ^= 0x40;
  CHECK(has(decode_error(m, Kind::parameters), "does not match"));
  m = good;
  poke(m, 56, std::uint32_t(0));  // num_groups
  CHECK(has(decode_error(m, Kind::parameters), "num_groups"));
  m = good;
  poke(m, 8, std::uint8_t(Dtype::u8));
  CHECK(has(decode_error(m, Kind::parameters), "header.dtype"));
  m = good;
  poke(m, 8, std::uint8_t(Dtype::f64));  // f64 halves the value count the bytes hold
  CHECK(has(decode_error(m, Kind::parameters), "blob: the groups hold"));
  // group 0's count (after num_groups, reserved, name length + "encoder")
  m = good;
  poke(m, 16 + 48 + 2 + 7, std::uint64_t(13));
  CHECK(has(decode_error(m, Kind::parameters), "blob: the groups hold"));

  Policy other(1);  // encoder one column wider
  const VectorX<float> before = other.store.values(0);
  const ParamUpdate u = decode_parameters(good.data(), good.size());
  std::string error;
  try {
    apply_policy_update(u, other.store, default_policy_groups());
  } catch (const std::invalid_argument& e) {
    error = e.what();
  }
  CHECK(has(error, "'encoder' with 12 values, this actor expects 'encoder' with 16"));
  CHECK(other.store.values(0) == before);
  ParamStore<double> wide;
  wide.add(groups::encoder, "w", 4, 3);
  wide.add(groups::actor, "w", 2, 5);
  CHECK_THROWS_WITH_AS(apply_policy_update(u, wide, default_policy_groups()), doctest::Contains("dtype f32, this actor uses f64"),
                       std::invalid_argument);
}

TEST_CASE("fuzz: random bytes and mutated valid messages only ever decode or throw DecodeError") {
  std::mt19937_64 rng(2026);
  std::vector<std::vector<std::uint8_t>> valid;
  valid.push_back(bytes_of(make_batch(4, true)));
  valid.push_back(bytes_of(make_batch(2, false, 3, 1, ObservationSpec{48, {}}, 6)));
  valid.push_back(params_message(Policy()));
  {
    Hello h;
    h.cameras = {CameraSpec{"c", 1, 64, 64}};
    h.state_dim = 48;
    h.action_dim = 6;
    valid.emplace_back();
    encode(h, valid.back());
    Ack a;
    a.text = "fine";
    valid.emplace_back();
    encode(a, valid.back());
  }
  long long decoded = 0, rejected = 0;
  const auto try_all = [&](const std::vector<std::uint8_t>& m) {
    for (Kind k : {Kind::hello, Kind::ack, Kind::transitions, Kind::parameters}) {
      try {
        switch (k) {
          case Kind::hello: decode_hello(m.data(), m.size()); break;
          case Kind::ack: decode_ack(m.data(), m.size()); break;
          case Kind::parameters: decode_parameters(m.data(), m.size()); break;
          case Kind::transitions: {
            const TransitionBatch b = decode_transitions(m.data(), m.size());
            // What decodes is self-consistent: the arrays match the sizes.
            REQUIRE(b.state.size() == std::size_t(b.count) * b.state_dim);
            REQUIRE(b.action.size() == std::size_t(b.count) * b.action_dim);
            REQUIRE(b.flag.size() == b.count);
            REQUIRE(b.image.size() == b.pixels.size());
            break;
          }
        }
        ++decoded;
      } catch (const DecodeError&) {
        ++rejected;
      }
    }
  };
  std::uniform_int_distribution<int> byte(0, 255);
  for (int it = 0; it < 3000; ++it) {  // random bytes, sometimes behind a valid header
    std::vector<std::uint8_t> m(std::size_t(rng() % 300));
    for (auto& x : m) x = std::uint8_t(byte(rng));
    if (it % 2 && m.size() >= kHeaderBytes) {
      std::memcpy(m.data(), valid[std::size_t(rng() % valid.size())].data(), 12);
      poke(m, 12, std::uint32_t(m.size() - kHeaderBytes));
    }
    try_all(m);
  }
  for (int it = 0; it < 20000; ++it) {  // mutations of valid messages
    std::vector<std::uint8_t> m = valid[std::size_t(it) % valid.size()];
    const int edits = 1 + int(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      switch (rng() % 5) {
        case 0: m[rng() % m.size()] = std::uint8_t(byte(rng)); break;  // any byte
        case 1: m.resize(rng() % (m.size() + 1)); break;               // truncate
        case 2: m.push_back(std::uint8_t(byte(rng))); break;           // extend
        case 3:
          if (m.size() >= 4) poke(m, (rng() % (m.size() - 3)), std::uint32_t(rng()));  // a random 32-bit field
          break;
        case 4:
          if (m.size() >= kHeaderBytes) poke(m, 12, std::uint32_t(m.size() - kHeaderBytes));  // keep the size consistent
          break;
      }
      if (m.empty()) m.push_back(0);
    }
    try_all(m);
  }
  CHECK(rejected > 0);
  CHECK(decoded > 0);  // some mutations (e.g. of a state value) stay valid
  MESSAGE("fuzz: " << decoded << " decoded, " << rejected << " rejected");
}

TEST_CASE("episode staging stores whole episodes only, with the trainer's takeover and demo rules") {
  const ObservationSpec spec{5, {CameraSpec{"wrist", 1, 4, 3}}};
  ReplayBuffer online(spec, 2, 100), demo(spec, 2, 100);
  Observation o, n;
  EpisodeStaging staging;
  // chunk 0 (3 transitions, first intervened) and chunk 1 (2, ends): nothing stored until the end
  TransitionBatch c0 = make_batch(3, false, 0, 0), c1 = make_batch(2, true, 0, 1);
  c0.flag = {0, flags::intervened, 0};
  c1.flag = {0, flags::terminated | flags::episode_end};
  CHECK(staging.accept(std::move(c0), -1) == EpisodeStaging::Outcome::staged);
  CHECK(staging.staged_transitions() == 3);
  CHECK(staging.accept(std::move(c1), -1) == EpisodeStaging::Outcome::complete);
  const CommitCounts c = commit_episode(staging.take(), online, demo, false, o, n);
  CHECK(c.online == 5);
  CHECK(c.interventions == 1);
  CHECK(online.size() == 5);
  CHECK(demo.size() == 1);
  CHECK(online.terminated()(0));   // the policy's step into the takeover: terminal
  CHECK(!online.terminated()(1));
  CHECK(online.intervened()(1));
  CHECK(online.terminated()(4));
  CHECK(online.states().col(0)(1) == doctest::Approx(0.5));
  CHECK(online.images()[0](3, 0) == 3);

  // a partial episode followed by a new chunk 0 (actor restarted): dropped, never stored
  CHECK(staging.accept(make_batch(4, false, 1, 0), 0) == EpisodeStaging::Outcome::staged);
  CHECK(staging.accept(make_batch(2, true, 2, 0), 0) == EpisodeStaging::Outcome::complete);
  CHECK(staging.dropped_episodes() == 1);
  CHECK(staging.dropped_transitions() == 4);
  staging.take();
  // a gap (chunk 2 after chunk 0) drops the staged chunk too
  CHECK(staging.accept(make_batch(4, false, 3, 0), 2) == EpisodeStaging::Outcome::staged);
  CHECK(staging.accept(make_batch(4, true, 3, 2), 2) == EpisodeStaging::Outcome::gap);
  CHECK(staging.empty());
  CHECK(staging.dropped_episodes() == 2);
  // an episode already committed is a duplicate
  CHECK(staging.accept(make_batch(2, true, 2, 0), 2) == EpisodeStaging::Outcome::duplicate);
  // a resent start of the staged episode replaces it without counting a drop
  CHECK(staging.accept(make_batch(4, false, 4, 0), 2) == EpisodeStaging::Outcome::staged);
  CHECK(staging.accept(make_batch(4, false, 4, 0), 2) == EpisodeStaging::Outcome::staged);
  CHECK(staging.dropped_episodes() == 2);
  CHECK(staging.staged_transitions() == 4);

  // an episode longer than the limit is dropped, not staged without bound
  EpisodeStaging bounded;
  CHECK(bounded.accept(make_batch(4, false, 9, 0), -1, 10) == EpisodeStaging::Outcome::staged);
  CHECK(bounded.accept(make_batch(4, false, 9, 1), -1, 10) == EpisodeStaging::Outcome::staged);
  CHECK(bounded.accept(make_batch(4, false, 9, 2), -1, 10) == EpisodeStaging::Outcome::too_long);
  CHECK(bounded.empty());
  CHECK(bounded.dropped_episodes() == 1);
  CHECK(bounded.dropped_transitions() == 12);

  // demonstrations go to the demo buffer only
  TransitionBatch d = make_batch(2, true, 5, 0);
  for (auto& f : d.flag) f |= flags::demonstration | flags::intervened;
  std::vector<TransitionBatch> episode;
  episode.push_back(std::move(d));
  const CommitCounts cd = commit_episode(episode, online, demo, false, o, n);
  CHECK(cd.online == 0);
  CHECK(cd.demo == 2);
  CHECK(online.size() == 5);
  CHECK(demo.size() == 3);

  TransitionBatch wrong = make_batch(2, true, 6, 0, ObservationSpec{4, {}}, 2);
  CHECK_THROWS_WITH_AS(check_against_spec(wrong, spec, 2), doctest::Contains("state_dim: expected 5, found 4"), std::invalid_argument);
}
