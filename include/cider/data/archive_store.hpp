#pragma once
// Bounded per-task archives of transitions and their on-disk form.
//
// make_archive() selects at most `capacity` transitions (and at most `capacity_bytes`) from a
// finished task's data by reservoir sampling: a uniform random subset, seeded. An archive is
// persisted as a directory readable by numpy: manifest.json (format, schema version, library
// version, per-field dtype, shape, checksum, plus meta: kind "cider.archive", task, observation
// spec, action_dim, counts, selection rule) and one .npy per field (state.npy of shape (N, D),
// image0.npy of shape (N, C*H*W), action.npy, reward.npy, terminated.npy, ...). Writes are atomic
// (temporary directory, then rename); loading validates everything and errors name the file and
// the field.

#include "cider/data/checkpoint.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/core/config_fields.hpp"

#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

namespace cider {

inline constexpr int kArchiveSchemaVersion = 1;

struct ArchiveConfig {
  Eigen::Index capacity = 10000;    // transitions; 0 = unbounded
  std::size_t capacity_bytes = 0;   // 0 = unbounded
  // Deterministic episodes of the policy handed over at the end of the task's stage, on the task,
  // archived whole beside the selection from its training data (within the capacity): the states
  // the kept policy visits, where its behaviour has to be retained.
  int policy_episodes = 0;

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.number("capacity", c.capacity, Range::closed(0, kMaxCapacity));
    v.number("capacity_bytes", c.capacity_bytes, Range::closed(0, 1e15));
    v.omit_if("policy_episodes", c.policy_episodes, 0);
    v.require(c.policy_episodes >= 0 && c.policy_episodes <= kMaxEpisodes, "policy_episodes: expected a value in [0, 1e6]");
  }
  void validate(const std::string& where = "ArchiveConfig") const { check_config(*this, where); }
};

struct Archive {
  std::string task;
  ReplayBuffer transitions;
  long long source_transitions = 0;  // how many the selection chose from
  long long kept_whole = 0;          // the first kept_whole transitions are from sources kept whole
};

inline std::size_t bytes_per_transition(const ObservationSpec& spec, int action_dim) {
  std::size_t pixels = 0;
  for (const CameraSpec& c : spec.cameras) pixels += std::size_t(c.pixels());
  return 2 * sizeof(float) * std::size_t(spec.state_dim) + 2 * pixels + sizeof(float) * std::size_t(action_dim + 1) + 3;
}

// Copies transition i of `from` into `to` (appending).
inline void append_transition(const ReplayBuffer& from, Eigen::Index i, ReplayBuffer& to) {
  Observation obs, next;
  obs.state = from.states().col(i);
  next.state = from.next_states().col(i);
  for (std::size_t c = 0; c < from.images().size(); ++c) {
    const auto& img = from.images()[c];
    const auto& nimg = from.next_images()[c];
    obs.images.emplace_back(img.col(i).data(), img.col(i).data() + img.rows());
    next.images.emplace_back(nimg.col(i).data(), nimg.col(i).data() + nimg.rows());
  }
  to.add(obs, from.actions().col(i), from.rewards()(i), next, from.terminated()(i), from.truncated()(i), from.intervened()(i));
}

// A source of transitions for an archive: a buffer and how many of its first columns to use; a
// source kept `whole` is archived entirely, ahead of the selection from the others.
struct ArchiveSource {
  const ReplayBuffer* buffer;
  Eigen::Index count;
  bool whole = false;
};

// Reservoir-samples the archive of a finished task from its sources (e.g. the online buffer, and
// the demonstrations at the head of the demo buffer) in the capacity that the whole sources leave.
inline Archive make_archive(const std::string& task, const std::vector<ArchiveSource>& sources, const ArchiveConfig& config,
                            std::uint64_t seed) {
  if (sources.empty()) throw std::invalid_argument("make_archive: no sources");
  const ReplayBuffer& first = *sources.front().buffer;
  Eigen::Index total = 0, whole = 0;
  for (const ArchiveSource& s : sources) {
    if (s.count < 0 || s.count > s.buffer->size())
      throw std::invalid_argument("make_archive: source count " + std::to_string(s.count) + " outside buffer of size " +
                                  std::to_string(s.buffer->size()));
    if (s.buffer->spec().state_dim != first.spec().state_dim || s.buffer->action_dim() != first.action_dim() ||
        s.buffer->spec().cameras.size() != first.spec().cameras.size())
      throw std::invalid_argument("make_archive: sources differ in observation spec or action size");
    total += s.count;
    if (s.whole) whole += s.count;
  }
  Eigen::Index capacity = config.capacity > 0 ? config.capacity : total;
  if (config.capacity_bytes > 0)
    capacity = std::min<Eigen::Index>(capacity, Eigen::Index(config.capacity_bytes / bytes_per_transition(first.spec(), first.action_dim())));
  capacity = std::min(capacity, total);
  if (capacity <= 0) throw std::invalid_argument("make_archive: the archive of '" + task + "' would be empty");
  if (whole > capacity)
    throw std::invalid_argument("make_archive: " + std::to_string(whole) + " transitions to keep whole in an archive of capacity " +
                                std::to_string(capacity));
  Archive a{task, ReplayBuffer(first.spec(), first.action_dim(), capacity), total};
  for (const ArchiveSource& s : sources)
    if (s.whole)
      for (Eigen::Index i = 0; i < s.count; ++i) append_transition(*s.buffer, i, a.transitions);
  a.kept_whole = whole;
  // Algorithm R over the other sources, concatenated: reservoir[j] holds (source, index).
  const Eigen::Index selected = capacity - whole;
  std::vector<std::pair<std::size_t, Eigen::Index>> reservoir;
  reservoir.reserve(std::size_t(selected));
  std::mt19937_64 rng(seed);
  Eigen::Index seen = 0;
  for (std::size_t s = 0; s < sources.size(); ++s)
    for (Eigen::Index i = 0; i < sources[s].count && !sources[s].whole; ++i, ++seen) {
      if (seen < selected) {
        reservoir.emplace_back(s, i);
      } else {
        const Eigen::Index j = std::uniform_int_distribution<Eigen::Index>(0, seen)(rng);
        if (j < selected) reservoir[std::size_t(j)] = {s, i};
      }
    }
  for (const auto& [s, i] : reservoir) append_transition(*sources[s].buffer, i, a.transitions);
  return a;
}

inline json observation_spec_to_json(const ObservationSpec& spec) {
  json cams = json::array();
  for (const CameraSpec& c : spec.cameras)
    cams.push_back({{"name", c.name}, {"channels", c.channels}, {"height", c.height}, {"width", c.width}});
  return {{"state_dim", spec.state_dim}, {"cameras", cams}};
}
inline ObservationSpec observation_spec_from_json(const json& j, const std::string& where) {
  ObservationSpec spec;
  spec.state_dim = json_get<int>(j, "state_dim", where);
  const json& cameras = json_member(j, "cameras", where);
  if (!cameras.is_array()) throw std::runtime_error(where + ": field 'cameras': expected an array, found " + cameras.dump());
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const std::string at = where + ".cameras[" + std::to_string(i) + "]";
    spec.cameras.push_back(CameraSpec{json_get<std::string>(cameras[i], "name", at), json_get<int>(cameras[i], "channels", at),
                                      json_get<int>(cameras[i], "height", at), json_get<int>(cameras[i], "width", at)});
  }
  try {
    check_observation_spec(spec, where);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
  return spec;
}

inline void save_archive(const Archive& a, const std::filesystem::path& dir) {
  CheckpointWriter w(dir);
  a.transitions.save(w, "");
  w.meta() = json{{"kind", "cider.archive"},
              {"schema", kArchiveSchemaVersion},
              {"task", a.task},
              {"observation_spec", observation_spec_to_json(a.transitions.spec())},
              {"action_dim", a.transitions.action_dim()},
              {"count", a.transitions.size()},
              {"source_transitions", a.source_transitions},
              {"selection", "reservoir (uniform random subset)"}};
  if (a.kept_whole > 0) {
    w.meta()["kept_whole"] = a.kept_whole;
    w.meta()["selection"] = "the first kept_whole whole (the handed-over policy's episodes), then a reservoir (uniform random subset)";
  }
  w.commit();
}

inline Archive load_archive(const std::filesystem::path& dir) {
  const CheckpointReader r(dir);
  const std::string where = (dir / "manifest.json").string() + ": meta";
  const json& m = r.meta();
  if (json_get<std::string>(m, "kind", where) != "cider.archive")
    throw std::runtime_error(where + ": kind is not 'cider.archive' (is this a checkpoint of something else?)");
  if (const int schema = json_get<int>(m, "schema", where); schema != kArchiveSchemaVersion)
    throw std::runtime_error(where + ": schema " + std::to_string(schema) + ", this library reads " + std::to_string(kArchiveSchemaVersion));
  const ObservationSpec spec = observation_spec_from_json(json_member(m, "observation_spec", where), where + ".observation_spec");
  const int action_dim = json_get<int>(m, "action_dim", where);
  const long long count = json_get<long long>(m, "count", where);
  if (count <= 0 || action_dim <= 0 || action_dim > kMaxActionDim)
    throw std::runtime_error(where + ": count must be positive and action_dim in [1, " + std::to_string(kMaxActionDim) + "]");
  // The files, not the manifest, bound the allocation: compare before allocating.
  const Eigen::Index stored = ReplayBuffer(spec, action_dim, 1).saved_size(r, "");
  if (stored != count)
    throw std::runtime_error(where + ": field 'count': expected the " + std::to_string(stored) + " transitions the files hold, found " +
                             std::to_string(count));
  Archive a{json_get<std::string>(m, "task", where), ReplayBuffer(spec, action_dim, Eigen::Index(count)),
            json_get<long long>(m, "source_transitions", where)};
  if (m.contains("kept_whole")) a.kept_whole = json_get<long long>(m, "kept_whole", where);
  if (a.kept_whole < 0 || a.kept_whole > count)
    throw std::runtime_error(where + ": field 'kept_whole': expected a value in [0, count = " + std::to_string(count) + "], found " +
                             std::to_string(a.kept_whole));
  CheckpointRestore restore(r);
  a.transitions.stage_restore(r, restore, "");
  restore.commit();
  return a;
}

// Archives of finished tasks under one root directory, one subdirectory per task in order
// ("00-<task>", "01-<task>", ...), kept in memory once loaded.
class ArchiveStore {
 public:
  explicit ArchiveStore(std::filesystem::path root) : root_(std::move(root)) {}

  // Saves the archive of the next task and keeps it.
  const Archive& add(Archive archive) {
    save_archive(archive, root_ / directory_name(archives_.size(), archive.task));
    archives_.push_back(std::move(archive));
    return archives_.back();
  }
  // Loads the first `count` archives under the root (every one by default), in order, replacing
  // what is in memory. A run interrupted between saving a stage's archive and its progress holds
  // one archive more than it completed stages: its resume loads only those it completed.
  void load(std::size_t count = std::numeric_limits<std::size_t>::max()) {
    archives_.clear();
    if (!std::filesystem::exists(root_)) return;
    std::vector<std::filesystem::path> dirs;
    for (const auto& e : std::filesystem::directory_iterator(root_))
      if (e.is_directory() && e.path().filename().string().front() != '.' && std::filesystem::exists(e.path() / "manifest.json"))
        dirs.push_back(e.path());
    std::sort(dirs.begin(), dirs.end());
    if (dirs.size() > count) dirs.resize(count);
    for (const auto& d : dirs) archives_.push_back(load_archive(d));
  }

  const std::vector<Archive>& archives() const { return archives_; }
  std::size_t size() const { return archives_.size(); }
  const Archive& operator[](std::size_t i) const { return archives_.at(i); }
  const std::filesystem::path& root() const { return root_; }

  // The subdirectory of the archive of task number k (0-based) named `task`: "kk-<task>".
  static std::string directory_name(std::size_t k, const std::string& task) {
    char prefix[24];
    std::snprintf(prefix, sizeof prefix, "%02zu-", k);
    std::string out;
    for (char c : task) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
    return prefix + (out.empty() ? "task" : out);
  }

 private:
  std::filesystem::path root_;
  std::vector<Archive> archives_;
};

}  // namespace cider
