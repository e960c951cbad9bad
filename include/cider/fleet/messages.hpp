#pragma once
// The fleet's four message kinds (schema 2), with an encoder and a checking decoder for each:
//   hello        actor -> learner  who I am, what I observe and act, which parameters I expect
//   ack          learner -> actor  accepted / rejected (with the reason) / hello required / stop,
//                                  the last episode committed, the newest parameter version
//   transitions  actor -> learner  a chunk of one episode's transitions with their flags
//   parameters   learner -> actor  a version number and the flat deployable parameters + hash
// Layouts, field by field, are in docs/fleet.md. A decoder either returns a whole message that
// passed every check or throws DecodeError; it never hands back a partly checked message.

#include "cider/core/env.hpp"
#include "cider/fleet/wire.hpp"

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace cider::fleet {

inline constexpr std::uint32_t kMaxCameras = 16;
inline constexpr std::uint32_t kMaxChunk = 1u << 16;  // transitions per message
inline constexpr std::uint32_t kMaxGroups = 64;
inline constexpr std::size_t kMaxName = 64;
inline constexpr std::size_t kMaxText = 1024;
inline constexpr std::uint64_t kMaxParameters = 1ull << 31;

// ---------------------------------------------------------------------------------------------
// hello

struct Hello {
  std::uint32_t actor_id = 0;
  std::uint64_t actor_session = 0;   // random per actor process: a new value means a restart
  std::uint64_t have_version = 0;    // parameter version the actor acts with (0: its initial ones)
  std::uint64_t param_session = 0;   // learner session that published them (0: the actor's initial ones)
  std::uint32_t state_dim = 0;
  std::uint32_t action_dim = 0;
  std::vector<CameraSpec> cameras;   // names are not sent; shapes are
  Dtype param_dtype = Dtype::f32;
  std::uint64_t layout_hash = 0;     // parameter_layout_hash() of the groups the actor expects
};

inline void encode(const Hello& m, std::vector<std::uint8_t>& out) {
  Writer w(Kind::hello, m.param_dtype, out);
  w.put(m.actor_id);
  w.put(std::uint32_t(0));
  w.put(m.actor_session);
  w.put(m.have_version);
  w.put(m.param_session);
  w.put(m.layout_hash);
  w.put(m.state_dim);
  w.put(m.action_dim);
  w.put(std::uint32_t(m.cameras.size()));
  for (const CameraSpec& c : m.cameras) {
    w.put(std::uint32_t(c.channels));
    w.put(std::uint32_t(c.height));
    w.put(std::uint32_t(c.width));
  }
  w.finish();
}

inline std::vector<CameraSpec> read_cameras(Reader& r) {
  const auto n = r.ranged<std::uint32_t>("num_cameras", 0, kMaxCameras);
  std::vector<CameraSpec> cams(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    cams[i].name = "camera" + std::to_string(i);
    cams[i].channels = int(r.ranged<std::uint32_t>("camera.channels", 1, kMaxCameraChannels));
    cams[i].height = int(r.ranged<std::uint32_t>("camera.height", 1, kMaxCameraSide));
    cams[i].width = int(r.ranged<std::uint32_t>("camera.width", 1, kMaxCameraSide));
    if (std::uint64_t(cams[i].channels) * std::uint64_t(cams[i].height) * std::uint64_t(cams[i].width) > std::uint64_t(kMaxCameraPixels))
      r.fail("camera " + std::to_string(i) + ": channels x height x width exceeds " + std::to_string(kMaxCameraPixels));
  }
  return cams;
}

inline Hello decode_hello(const void* data, std::size_t size) {
  Reader r(data, size, "hello");
  const Header h = read_header(r, size);
  if (h.kind != std::uint16_t(Kind::hello)) r.fail(std::string("header.kind: expected hello, found ") + kind_name(h.kind));
  if (h.dtype != std::uint8_t(Dtype::f32) && h.dtype != std::uint8_t(Dtype::f64))
    r.fail(std::string("header.dtype: expected f32 or f64 (the actor's parameter type), found ") + dtype_name(h.dtype));
  Hello m;
  m.param_dtype = Dtype(h.dtype);
  m.actor_id = r.get<std::uint32_t>("actor_id");
  r.zero(r.get<std::uint32_t>("reserved"), "reserved");
  m.actor_session = r.get<std::uint64_t>("actor_session");
  m.have_version = r.get<std::uint64_t>("have_version");
  m.param_session = r.get<std::uint64_t>("param_session");
  m.layout_hash = r.get<std::uint64_t>("layout_hash");
  m.state_dim = r.ranged<std::uint32_t>("state_dim", 0, kMaxStateDim);
  m.action_dim = r.ranged<std::uint32_t>("action_dim", 1, kMaxActionDim);
  m.cameras = read_cameras(r);
  r.end();
  return m;
}

// ---------------------------------------------------------------------------------------------
// ack

enum class AckStatus : std::uint32_t {
  ok = 0,              // hello accepted, or an episode committed
  rejected = 1,        // the actor's spec, layout or a message was refused; text says why
  hello_required = 2,  // the learner does not know this connection (e.g. it restarted)
  stop = 3,            // the run is over: the actor should finish
};
inline const char* status_name(AckStatus s) {
  switch (s) {
    case AckStatus::ok: return "ok";
    case AckStatus::rejected: return "rejected";
    case AckStatus::hello_required: return "hello_required";
    case AckStatus::stop: return "stop";
  }
  return "unknown";
}

struct Ack {
  std::uint64_t learner_session = 0;
  std::uint32_t actor_id = 0;
  AckStatus status = AckStatus::ok;
  std::int64_t committed_episode = -1;  // the actor's newest episode the learner has stored (-1: none)
  std::uint64_t latest_version = 0;     // newest parameter version the learner has published
  std::string text;                     // the reason of a rejection
};

inline void encode(const Ack& m, std::vector<std::uint8_t>& out) {
  Writer w(Kind::ack, Dtype::none, out);
  w.put(m.learner_session);
  w.put(m.actor_id);
  w.put(std::uint32_t(m.status));
  w.put(m.committed_episode);
  w.put(m.latest_version);
  w.string(m.text.substr(0, kMaxText), kMaxText);
  w.finish();
}

inline Ack decode_ack(const void* data, std::size_t size) {
  Reader r(data, size, "ack");
  const Header h = read_header(r, size);
  if (h.kind != std::uint16_t(Kind::ack)) r.fail(std::string("header.kind: expected ack, found ") + kind_name(h.kind));
  if (h.dtype != std::uint8_t(Dtype::none)) r.fail(std::string("header.dtype: expected none, found ") + dtype_name(h.dtype));
  Ack m;
  m.learner_session = r.get<std::uint64_t>("learner_session");
  m.actor_id = r.get<std::uint32_t>("actor_id");
  m.status = AckStatus(r.ranged<std::uint32_t>("status", 0, 3));
  m.committed_episode = r.get<std::int64_t>("committed_episode");
  if (m.committed_episode < -1) r.fail("committed_episode: expected -1 or more, found " + std::to_string(m.committed_episode));
  m.latest_version = r.get<std::uint64_t>("latest_version");
  m.text = r.string(kMaxText, "text");
  r.end();
  return m;
}

// ---------------------------------------------------------------------------------------------
// transitions

namespace flags {
inline constexpr std::uint8_t intervened = 1;     // the operator's action replaced the policy's
inline constexpr std::uint8_t terminated = 2;     // absorbing: no bootstrap
inline constexpr std::uint8_t truncated = 4;      // time limit: bootstrap
inline constexpr std::uint8_t episode_end = 8;    // last transition of the episode (terminated or truncated)
inline constexpr std::uint8_t demonstration = 16; // part of a full operator demonstration (demo buffer only)
inline constexpr std::uint8_t all = 31;
}  // namespace flags

// One chunk of one episode. Arrays hold `count` transitions, each field contiguous per
// transition (state: count x state_dim floats, transition-major). Chunks of an episode carry
// chunk_index 0, 1, 2, ... and only the last carries episode_end.
struct TransitionBatch {
  std::uint32_t actor_id = 0;
  std::uint64_t actor_session = 0;
  std::uint64_t episode_id = 0;
  std::uint32_t chunk_index = 0;
  std::uint64_t param_version = 0;  // parameters the actor acted with at the chunk's first step
  std::uint32_t count = 0;
  std::uint32_t state_dim = 0;
  std::uint32_t action_dim = 0;
  std::vector<std::uint32_t> pixels;  // per camera: channels x height x width
  std::vector<float> state, next_state, action, reward;
  std::vector<std::uint8_t> flag;
  std::vector<std::vector<std::uint8_t>> image, next_image;  // per camera: count x pixels

  // Sizes every array for `capacity` transitions (the actor's staging; count stays 0).
  void reserve_for(const ObservationSpec& spec, int actions, std::uint32_t capacity) {
    state_dim = std::uint32_t(spec.state_dim);
    action_dim = std::uint32_t(actions);
    pixels.clear();
    for (const CameraSpec& c : spec.cameras) pixels.push_back(std::uint32_t(c.pixels()));
    state.resize(std::size_t(capacity) * state_dim);
    next_state.resize(state.size());
    action.resize(std::size_t(capacity) * action_dim);
    reward.resize(capacity);
    flag.resize(capacity);
    image.resize(pixels.size());
    next_image.resize(pixels.size());
    for (std::size_t c = 0; c < pixels.size(); ++c) {
      image[c].resize(std::size_t(capacity) * pixels[c]);
      next_image[c].resize(image[c].size());
    }
  }
  bool ends_episode() const { return count > 0 && (flag[count - 1] & flags::episode_end); }
};

// Encodes the first `count` transitions of every array.
inline void encode(const TransitionBatch& m, std::vector<std::uint8_t>& out) {
  const std::size_t n = m.count;
  if (m.state.size() < n * m.state_dim || m.next_state.size() < n * m.state_dim || m.action.size() < n * m.action_dim ||
      m.reward.size() < n || m.flag.size() < n || m.image.size() != m.pixels.size() || m.next_image.size() != m.pixels.size())
    throw std::invalid_argument("fleet: TransitionBatch arrays are shorter than count x dims");
  for (std::size_t c = 0; c < m.pixels.size(); ++c)
    if (m.image[c].size() < n * m.pixels[c] || m.next_image[c].size() < n * m.pixels[c])
      throw std::invalid_argument("fleet: TransitionBatch image arrays are shorter than count x pixels");
  Writer w(Kind::transitions, Dtype::f32, out);
  w.put(m.actor_id);
  w.put(m.chunk_index);
  w.put(m.actor_session);
  w.put(m.episode_id);
  w.put(m.param_version);
  w.put(m.count);
  w.put(m.state_dim);
  w.put(m.action_dim);
  w.put(std::uint32_t(m.pixels.size()));
  for (std::uint32_t p : m.pixels) w.put(p);
  w.bytes(m.state.data(), n * m.state_dim * 4);
  w.bytes(m.next_state.data(), n * m.state_dim * 4);
  w.bytes(m.action.data(), n * m.action_dim * 4);
  w.bytes(m.reward.data(), n * 4);
  w.bytes(m.flag.data(), n);
  for (std::size_t c = 0; c < m.pixels.size(); ++c) {
    w.bytes(m.image[c].data(), n * m.pixels[c]);
    w.bytes(m.next_image[c].data(), n * m.pixels[c]);
  }
  w.finish();
}

namespace detail {
inline void read_floats(Reader& r, std::vector<float>& dst, std::uint64_t count, const char* field) {
  const std::uint8_t* p = r.array(count, 4, field);
  dst.resize(std::size_t(count));
  if (count) std::memcpy(dst.data(), p, std::size_t(count) * 4);
  for (std::size_t i = 0; i < dst.size(); ++i)
    if (!std::isfinite(dst[i])) r.fail(std::string(field) + ": element " + std::to_string(i) + " is NaN or Inf");
}
inline void read_bytes(Reader& r, std::vector<std::uint8_t>& dst, std::uint64_t count, const char* field) {
  const std::uint8_t* p = r.array(count, 1, field);
  dst.assign(p, p + count);
}
}  // namespace detail

inline TransitionBatch decode_transitions(const void* data, std::size_t size) {
  Reader r(data, size, "transitions");
  const Header h = read_header(r, size);
  if (h.kind != std::uint16_t(Kind::transitions)) r.fail(std::string("header.kind: expected transitions, found ") + kind_name(h.kind));
  if (h.dtype != std::uint8_t(Dtype::f32)) r.fail(std::string("header.dtype: expected f32, found ") + dtype_name(h.dtype));
  TransitionBatch m;
  m.actor_id = r.get<std::uint32_t>("actor_id");
  m.chunk_index = r.get<std::uint32_t>("chunk_index");
  m.actor_session = r.get<std::uint64_t>("actor_session");
  m.episode_id = r.get<std::uint64_t>("episode_id");
  m.param_version = r.get<std::uint64_t>("param_version");
  m.count = r.ranged<std::uint32_t>("count", 1, kMaxChunk);
  m.state_dim = r.ranged<std::uint32_t>("state_dim", 0, kMaxStateDim);
  m.action_dim = r.ranged<std::uint32_t>("action_dim", 1, kMaxActionDim);
  const auto cams = r.ranged<std::uint32_t>("num_cameras", 0, kMaxCameras);
  for (std::uint32_t c = 0; c < cams; ++c) m.pixels.push_back(r.ranged<std::uint32_t>("camera.pixels", 1, kMaxCameraPixels));
  // The sizes now fix the body: check it before reading (or allocating) anything large.
  std::uint64_t per = 8ull * m.state_dim + 4ull * m.action_dim + 4 + 1;
  for (std::uint32_t p : m.pixels) per += 2ull * p;
  if (per * m.count != r.remaining())
    r.fail("arrays: count " + std::to_string(m.count) + " x " + std::to_string(per) + " bytes per transition = " +
           std::to_string(per * m.count) + " bytes expected, " + std::to_string(r.remaining()) + " present");
  const std::uint64_t n = m.count;
  detail::read_floats(r, m.state, n * m.state_dim, "state");
  detail::read_floats(r, m.next_state, n * m.state_dim, "next_state");
  detail::read_floats(r, m.action, n * m.action_dim, "action");
  for (std::size_t i = 0; i < m.action.size(); ++i)
    if (m.action[i] < -1.f || m.action[i] > 1.f) r.fail("action: element " + std::to_string(i) + " lies outside [-1, 1]");
  detail::read_floats(r, m.reward, n, "reward");
  detail::read_bytes(r, m.flag, n, "flags");
  m.image.resize(cams);
  m.next_image.resize(cams);
  for (std::uint32_t c = 0; c < cams; ++c) {
    detail::read_bytes(r, m.image[c], n * m.pixels[c], "image");
    detail::read_bytes(r, m.next_image[c], n * m.pixels[c], "next_image");
  }
  r.end();
  const bool demo = m.flag[0] & flags::demonstration;
  for (std::uint32_t i = 0; i < m.count; ++i) {
    const std::uint8_t f = m.flag[i];
    const std::string at = "flags[" + std::to_string(i) + "]";
    if (f & ~flags::all) r.fail(at + ": unknown bits set (" + std::to_string(f) + ")");
    if ((f & flags::episode_end) && i + 1 != m.count) r.fail(at + ": episode_end before the last transition of the chunk");
    if ((f & (flags::terminated | flags::truncated)) && !(f & flags::episode_end))
      r.fail(at + ": terminated or truncated without episode_end");
    if ((f & flags::episode_end) && !(f & (flags::terminated | flags::truncated)))
      r.fail(at + ": episode_end without terminated or truncated");
    if (bool(f & flags::demonstration) != demo) r.fail(at + ": demonstration and policy transitions mixed in one chunk");
  }
  return m;
}

// ---------------------------------------------------------------------------------------------
// parameters

struct GroupLayout {
  std::string name;
  std::uint64_t count = 0;  // values
};

// A decoded parameter update. `data` points into the received message (valid while it lives):
// the values of every group in order, `dtype` elements, already checked against `hash`.
struct ParamUpdate {
  std::uint64_t learner_session = 0;
  std::uint64_t version = 0;
  std::uint64_t learner_steps = 0;
  std::uint64_t sent_ns = 0;  // sender's steady clock (CLOCK_MONOTONIC on Linux: one clock per machine)
  std::uint64_t backlog = 0;  // learner steps the learner owes its ratio at this version (0: keeping up)
  Dtype dtype = Dtype::f32;
  std::vector<GroupLayout> groups;
  std::uint64_t hash = 0;
  const std::uint8_t* data = nullptr;
  std::size_t bytes = 0;
};

// The hash of a parameter layout (group names, sizes and scalar type): actor and learner must agree.
inline std::uint64_t parameter_layout_hash(const std::vector<GroupLayout>& groups, Dtype dtype) {
  std::vector<std::uint8_t> b;
  b.push_back(std::uint8_t(dtype));
  for (const GroupLayout& g : groups) {
    b.insert(b.end(), g.name.begin(), g.name.end());
    b.push_back(0);
    for (int i = 0; i < 8; ++i) b.push_back(std::uint8_t(g.count >> (8 * i)));
  }
  return blob_hash(b.data(), b.size());
}

// Writes a parameter message from the blob of all groups' values (`data`, `bytes` long).
inline void encode_parameters(const ParamUpdate& m, const void* data, std::size_t bytes, std::vector<std::uint8_t>& out) {
  Writer w(Kind::parameters, m.dtype, out);
  w.put(m.learner_session);
  w.put(m.version);
  w.put(m.learner_steps);
  w.put(m.sent_ns);
  w.put(m.backlog);
  w.put(std::uint32_t(m.groups.size()));
  w.put(std::uint32_t(0));
  for (const GroupLayout& g : m.groups) {
    w.string(g.name, kMaxName);
    w.put(g.count);
  }
  w.put(blob_hash(data, bytes));
  w.bytes(data, bytes);
  w.finish();
}

inline ParamUpdate decode_parameters(const void* data, std::size_t size) {
  Reader r(data, size, "parameters");
  const Header h = read_header(r, size);
  if (h.kind != std::uint16_t(Kind::parameters)) r.fail(std::string("header.kind: expected parameters, found ") + kind_name(h.kind));
  if (h.dtype != std::uint8_t(Dtype::f32) && h.dtype != std::uint8_t(Dtype::f64))
    r.fail(std::string("header.dtype: expected f32 or f64, found ") + dtype_name(h.dtype));
  ParamUpdate m;
  m.dtype = Dtype(h.dtype);
  m.learner_session = r.get<std::uint64_t>("learner_session");
  m.version = r.get<std::uint64_t>("version");
  m.learner_steps = r.get<std::uint64_t>("learner_steps");
  m.sent_ns = r.get<std::uint64_t>("sent_ns");
  m.backlog = r.get<std::uint64_t>("backlog");
  const auto n = r.ranged<std::uint32_t>("num_groups", 1, kMaxGroups);
  r.zero(r.get<std::uint32_t>("reserved"), "reserved");
  std::uint64_t total = 0;
  for (std::uint32_t g = 0; g < n; ++g) {
    GroupLayout gl;
    gl.name = r.string(kMaxName, "group.name");
    if (gl.name.empty()) r.fail("group " + std::to_string(g) + ": empty name");
    gl.count = r.ranged<std::uint64_t>("group.count", 1, kMaxParameters);
    total += gl.count;
    if (total > kMaxParameters) r.fail("groups: more than " + std::to_string(kMaxParameters) + " values in all");
    m.groups.push_back(std::move(gl));
  }
  m.hash = r.get<std::uint64_t>("hash");
  const std::size_t elem = dtype_size(m.dtype);
  if (total * elem != r.remaining())
    r.fail("blob: the groups hold " + std::to_string(total) + " values of " + std::to_string(elem) + " bytes = " +
           std::to_string(total * elem) + " bytes, the message carries " + std::to_string(r.remaining()));
  m.bytes = std::size_t(total * elem);
  m.data = r.array(m.bytes, 1, "blob");
  r.end();
  const std::uint64_t found = blob_hash(m.data, m.bytes);
  if (found != m.hash) {
    char buf[120];
    std::snprintf(buf, sizeof buf, "blob: hash 0x%016llx does not match the header's 0x%016llx (corrupted in transit)",
                  static_cast<unsigned long long>(found), static_cast<unsigned long long>(m.hash));
    r.fail(buf);
  }
  return m;
}

}  // namespace cider::fleet
