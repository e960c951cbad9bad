#pragma once
// The learner's rule for incoming chunks: an actor's episode is staged chunk by chunk and stored
// in the replay buffers only when its last chunk (episode_end) has arrived. A partial episode is
// dropped, never stored in part and never stored as truncated: when its actor restarts, times out,
// or a chunk is missing (a gap in chunk_index), the staged chunks are discarded and counted.
// Dropping rather than truncating keeps every stored episode exactly as the actor lived it (its
// last operator takeover, its final flags), at the cost of the few steps lost with a dead actor.
//
// Committing applies the same rules as OnlineTrainer: every policy transition goes to the online
// buffer, intervened ones to the demo buffer as well; full demonstrations only to the demo
// buffer; unless bootstrap_into_takeover, the policy's transition right before an operator
// takeover is stored as terminal in the online buffer.

#include "cider/data/replay_buffer.hpp"
#include "cider/fleet/messages.hpp"

#include <string>
#include <vector>

namespace cider::fleet {

// Checks a decoded chunk against the learner's observation and action spec; throws
// std::invalid_argument with expected vs found.
inline void check_against_spec(const TransitionBatch& b, const ObservationSpec& spec, int action_dim) {
  const auto mismatch = [](const std::string& what, long long expected, long long found) {
    throw std::invalid_argument("fleet transitions: " + what + ": expected " + std::to_string(expected) + ", found " +
                                std::to_string(found));
  };
  if (b.state_dim != std::uint32_t(spec.state_dim)) mismatch("state_dim", spec.state_dim, b.state_dim);
  if (b.action_dim != std::uint32_t(action_dim)) mismatch("action_dim", action_dim, b.action_dim);
  if (b.pixels.size() != spec.cameras.size()) mismatch("cameras", static_cast<long long>(spec.cameras.size()), static_cast<long long>(b.pixels.size()));
  for (std::size_t c = 0; c < b.pixels.size(); ++c)
    if (b.pixels[c] != std::uint32_t(spec.cameras[c].pixels()))
      mismatch("camera " + std::to_string(c) + " pixels", spec.cameras[c].pixels(), b.pixels[c]);
}

struct CommitCounts {
  long long online = 0, demo = 0, interventions = 0;
};

// Stores a whole episode (its chunks in order). Every chunk was checked by the decoder and
// against the spec, so no add() can fail half way.
inline CommitCounts commit_episode(const std::vector<TransitionBatch>& chunks, ReplayBuffer& online, ReplayBuffer& demo,
                                   bool bootstrap_into_takeover, Observation& obs, Observation& next) {
  CommitCounts counts;
  // Flattened view: (chunk, index) of every transition, for the look-ahead of the takeover rule.
  std::vector<std::pair<std::size_t, std::uint32_t>> all;
  for (std::size_t c = 0; c < chunks.size(); ++c)
    for (std::uint32_t i = 0; i < chunks[c].count; ++i) all.emplace_back(c, i);
  for (std::size_t k = 0; k < all.size(); ++k) {
    const TransitionBatch& b = chunks[all[k].first];
    const std::uint32_t i = all[k].second;
    const std::size_t sd = b.state_dim, ad = b.action_dim;
    obs.state = Eigen::Map<const Vector>(b.state.data() + i * sd, Eigen::Index(sd));
    next.state = Eigen::Map<const Vector>(b.next_state.data() + i * sd, Eigen::Index(sd));
    obs.images.resize(b.pixels.size());
    next.images.resize(b.pixels.size());
    for (std::size_t c = 0; c < b.pixels.size(); ++c) {
      const std::size_t p = b.pixels[c];
      obs.images[c].assign(b.image[c].begin() + std::ptrdiff_t(i * p), b.image[c].begin() + std::ptrdiff_t((i + 1) * p));
      next.images[c].assign(b.next_image[c].begin() + std::ptrdiff_t(i * p), b.next_image[c].begin() + std::ptrdiff_t((i + 1) * p));
    }
    const Vector action = Eigen::Map<const Vector>(b.action.data() + i * ad, Eigen::Index(ad));
    const std::uint8_t f = b.flag[i];
    const bool terminated = f & flags::terminated, truncated = f & flags::truncated, intervened = f & flags::intervened;
    if (f & flags::demonstration) {
      demo.add(obs, action, b.reward[i], next, terminated, truncated, true);
      ++counts.demo;
      continue;
    }
    bool next_intervened = false;
    if (k + 1 < all.size()) next_intervened = chunks[all[k + 1].first].flag[all[k + 1].second] & flags::intervened;
    const bool into_takeover = !intervened && next_intervened && !bootstrap_into_takeover;
    online.add(obs, action, b.reward[i], next, terminated || into_takeover, truncated, intervened);
    ++counts.online;
    if (intervened) {
      demo.add(obs, action, b.reward[i], next, terminated, truncated, true);
      ++counts.demo;
      ++counts.interventions;
    }
  }
  return counts;
}

// One actor's episode in flight.
class EpisodeStaging {
 public:
  enum class Outcome { staged, complete, gap, duplicate, too_long };

  // Takes a checked chunk. Returns `complete` when it ended the episode (then take() it), `gap`
  // when it does not continue the staged episode (the staged chunks and this one are dropped),
  // `duplicate` when its episode was committed already (ignored). A chunk 0 always starts a new
  // episode, dropping a staged partial one (counted in dropped_*). `too_long` when the episode
  // would exceed max_transitions: it is dropped, so that an actor that never ends its episodes
  // cannot fill the learner's memory.
  Outcome accept(TransitionBatch&& b, std::int64_t last_committed, long long max_transitions = 1LL << 40) {
    if (std::int64_t(b.episode_id) <= last_committed) return Outcome::duplicate;
    if (b.chunk_index == 0) {
      if (!chunks_.empty() && b.episode_id == episode_) chunks_.clear();  // the actor resends the episode from its start
      else drop();
      episode_ = b.episode_id;
    } else if (chunks_.empty() || b.episode_id != episode_ || b.chunk_index != chunks_.size()) {
      drop();
      return Outcome::gap;
    }
    if (staged_transitions() + b.count > max_transitions) {
      chunks_.push_back(std::move(b));
      drop();
      return Outcome::too_long;
    }
    const bool end = b.ends_episode();
    chunks_.push_back(std::move(b));
    return end ? Outcome::complete : Outcome::staged;
  }
  // The staged chunks of a completed episode (the staging is empty afterwards).
  std::vector<TransitionBatch> take() {
    std::vector<TransitionBatch> out;
    out.swap(chunks_);
    return out;
  }
  // Discards a partial episode; returns the number of transitions dropped.
  long long drop() {
    long long n = 0;
    for (const TransitionBatch& c : chunks_) n += c.count;
    if (!chunks_.empty()) {
      ++dropped_episodes_;
      dropped_transitions_ += n;
    }
    chunks_.clear();
    return n;
  }
  bool empty() const { return chunks_.empty(); }
  std::uint64_t episode() const { return episode_; }
  long long staged_transitions() const {
    long long n = 0;
    for (const TransitionBatch& c : chunks_) n += c.count;
    return n;
  }
  long long dropped_episodes() const { return dropped_episodes_; }
  long long dropped_transitions() const { return dropped_transitions_; }

 private:
  std::vector<TransitionBatch> chunks_;
  std::uint64_t episode_ = 0;
  long long dropped_episodes_ = 0, dropped_transitions_ = 0;
};

}  // namespace cider::fleet
