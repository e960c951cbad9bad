#pragma once
// Replay storage for one stream of transitions (online, or demonstrations + interventions): a
// ring buffer of fixed capacity. State vectors are stored as float, camera images as uint8;
// terminated and truncated are kept apart (only termination stops the bootstrap). Sampling fills
// columns of a Batch (features x batch, images scaled to [0, 1]).

#include "cider/core/env.hpp"
#include "cider/core/params.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

using ByteMatrix = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic>;

// A sampled minibatch; reuse one object across updates so its storage is kept.
template <class T>
struct Batch {
  Matrix<T> state, next_state;                  // state_dim x B
  std::vector<Matrix<T>> image, next_image;     // per camera: (C*H*W) x B in [0, 1]
  Matrix<T> action;                             // action_dim x B, in (-1, 1)
  Matrix<T> reward;                             // 1 x B
  Matrix<T> not_terminated;                     // 1 x B: 0 where the episode terminated
  Eigen::Index demo_begin = 0;                  // columns [demo_begin, B) come from demonstrations

  void resize(const ObservationSpec& spec, int action_dim, Eigen::Index batch) {
    state.resize(spec.state_dim, batch);
    next_state.resize(spec.state_dim, batch);
    image.resize(spec.cameras.size());
    next_image.resize(spec.cameras.size());
    for (std::size_t c = 0; c < spec.cameras.size(); ++c) {
      image[c].resize(spec.cameras[c].pixels(), batch);
      next_image[c].resize(spec.cameras[c].pixels(), batch);
    }
    action.resize(action_dim, batch);
    reward.resize(1, batch);
    not_terminated.resize(1, batch);
  }
  Eigen::Index size() const { return action.cols(); }
};

class ReplayBuffer {
 public:
  ReplayBuffer() = default;
  ReplayBuffer(ObservationSpec spec, int action_dim, Eigen::Index capacity) : spec_(std::move(spec)), action_dim_(action_dim) {
    if (capacity <= 0) throw std::invalid_argument("ReplayBuffer: capacity must be positive");
    if (action_dim <= 0 || action_dim > kMaxActionDim)
      throw std::invalid_argument("ReplayBuffer: action_dim must be in [1, " + std::to_string(kMaxActionDim) + "], found " +
                                  std::to_string(action_dim));
    check_observation_spec(spec_, "ReplayBuffer: observation spec");
    state_.resize(spec_.state_dim, capacity);
    next_state_.resize(spec_.state_dim, capacity);
    for (const CameraSpec& c : spec_.cameras) {
      image_.emplace_back(c.pixels(), capacity);
      next_image_.emplace_back(c.pixels(), capacity);
    }
    action_.resize(action_dim, capacity);
    reward_.resize(capacity);
    terminated_.resize(capacity);
    truncated_.resize(capacity);
    intervened_.resize(capacity);
  }

  void add(const Observation& obs, const Vector& action, double reward, const Observation& next, bool terminated,
           bool truncated, bool intervened) {
    check(obs, "observation");
    check(next, "next observation");
    if (action.size() != action_dim_)
      throw std::invalid_argument("ReplayBuffer: action has " + std::to_string(action.size()) + " entries, expected " +
                                  std::to_string(action_dim_));
    check_values(obs.state, next.state, action, reward, "ReplayBuffer");
    const Eigen::Index i = next_;
    state_.col(i) = obs.state;
    next_state_.col(i) = next.state;
    for (std::size_t c = 0; c < image_.size(); ++c) {
      image_[c].col(i) = Eigen::Map<const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>>(obs.images[c].data(), image_[c].rows());
      next_image_[c].col(i) =
          Eigen::Map<const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>>(next.images[c].data(), next_image_[c].rows());
    }
    action_.col(i) = action;
    reward_(i) = static_cast<float>(reward);
    terminated_(i) = terminated;
    truncated_(i) = truncated;
    intervened_(i) = intervened;
    next_ = (next_ + 1) % capacity();
    size_ = std::min(size_ + 1, capacity());
    ++added_;
  }

  // Fills columns [offset, offset + count) of batch with transitions drawn uniformly from rows
  // [begin, size()) (a ring that has not wrapped keeps its rows in the order they were added).
  template <class T>
  void sample_into(Batch<T>& batch, Eigen::Index offset, Eigen::Index count, std::mt19937_64& rng, Eigen::Index begin = 0) const {
    if (count == 0) return;
    if (size_ == 0) throw std::logic_error("ReplayBuffer: sampling from an empty buffer");
    if (begin < 0 || begin >= size_)
      throw std::logic_error("ReplayBuffer: sampling from row " + std::to_string(begin) + " of a buffer of " + std::to_string(size_));
    std::uniform_int_distribution<Eigen::Index> pick(begin, size_ - 1);
    for (Eigen::Index j = offset; j < offset + count; ++j) copy_into(batch, j, pick(rng));
  }

  // Copies stored transition i into column j of batch.
  template <class T>
  void copy_into(Batch<T>& batch, Eigen::Index j, Eigen::Index i) const {
    copy_observation_into(batch.state, batch.image, j, i);
    batch.next_state.col(j) = next_state_.col(i).template cast<T>();
    for (std::size_t c = 0; c < image_.size(); ++c)
      batch.next_image[c].col(j) = next_image_[c].col(i).template cast<T>() * T(1.0 / 255.0);
    batch.action.col(j) = action_.col(i).template cast<T>();
    batch.reward(0, j) = T(reward_(i));
    batch.not_terminated(0, j) = terminated_(i) ? T(0) : T(1);
  }

  // Copies only the observation (state and images) of transition i into column j.
  template <class T>
  void copy_observation_into(Matrix<T>& state, std::vector<Matrix<T>>& images, Eigen::Index j, Eigen::Index i) const {
    state.col(j) = state_.col(i).template cast<T>();
    for (std::size_t c = 0; c < image_.size(); ++c) images[c].col(j) = image_[c].col(i).template cast<T>() * T(1.0 / 255.0);
  }

  Eigen::Index size() const { return size_; }
  // Slot of the most recently added transition.
  Eigen::Index last_index() const {
    if (size_ == 0) throw std::logic_error("ReplayBuffer: last_index of an empty buffer");
    return (next_ + capacity() - 1) % capacity();
  }
  // Marks a stored transition as terminal (no bootstrap from its next observation).
  void set_terminated(Eigen::Index i) {
    if (i < 0 || i >= size_) throw std::out_of_range("ReplayBuffer: set_terminated index out of range");
    terminated_(i) = true;
  }
  Eigen::Index capacity() const { return action_.cols(); }
  long long total_added() const { return added_; }
  bool empty() const { return size_ == 0; }
  // Whether the ring has overwritten a row (its rows are then no longer in the order they were added).
  bool wrapped() const { return added_ > size_; }
  void clear() { next_ = size_ = 0; added_ = 0; }
  const ObservationSpec& spec() const { return spec_; }
  int action_dim() const { return action_dim_; }

  // Stored fields, columns [0, size()) valid (ring order); exposed for archives and checkpoints.
  const Eigen::MatrixXf& states() const { return state_; }
  const Eigen::MatrixXf& next_states() const { return next_state_; }
  const std::vector<ByteMatrix>& images() const { return image_; }
  const std::vector<ByteMatrix>& next_images() const { return next_image_; }
  const Eigen::MatrixXf& actions() const { return action_; }
  const Eigen::VectorXf& rewards() const { return reward_; }
  const Eigen::Matrix<bool, Eigen::Dynamic, 1>& terminated() const { return terminated_; }
  const Eigen::Matrix<bool, Eigen::Dynamic, 1>& truncated() const { return truncated_; }
  const Eigen::Matrix<bool, Eigen::Dynamic, 1>& intervened() const { return intervened_; }

  // Checkpoint form: the valid columns of every field under "<prefix>/...", plus cursor and counts.
  // Works with CheckpointWriter (data/checkpoint.hpp); templated so this header needs no JSON.
  template <class Writer>
  void save(Writer& w, const std::string& prefix) const {
    const std::string p = prefix.empty() ? "" : prefix + "/";
    for_each_field(*this, [&](const std::string& name, auto& field, std::size_t rows) {
      w.add(p + name, {std::size_t(size_), rows}, field.data());
    });
    w.add_scalar(p + "cursor", std::int64_t(next_));
    w.add_scalar(p + "size", std::int64_t(size_));
    w.add_scalar(p + "added", std::int64_t(added_));
    w.add_scalar(p + "capacity", std::int64_t(capacity()));
  }
  // Stages a restore from a CheckpointReader into `restore` (a CheckpointRestore): checked now,
  // applied on restore.commit(). The buffer must have the same spec, and the same capacity if the
  // saved ring had wrapped (otherwise at least its size).
  template <class Reader, class Restore>
  void stage_restore(const Reader& r, Restore& restore, const std::string& prefix) {
    const std::string p = prefix.empty() ? "" : prefix + "/";
    const std::string owner = "replay buffer '" + prefix + "'";
    const auto size = saved_size(r, prefix);
    auto cursor = r.template scalar<std::int64_t>(p + "cursor", owner);
    const auto added = r.template scalar<std::int64_t>(p + "added", owner);
    const auto saved_capacity = r.template scalar<std::int64_t>(p + "capacity", owner);
    // A ring that has wrapped keeps its order only in the same capacity; one that has not can grow.
    if (added > size && saved_capacity != capacity())
      throw std::runtime_error(owner + ": a full ring saved with capacity " + std::to_string(saved_capacity) +
                               " cannot be restored into capacity " + std::to_string(capacity()));
    if (added == size && size < capacity()) cursor = size;
    r.check_restored(owner, [&] { check_counters(cursor, size, added); });
    auto staged = std::make_shared<ReplayBuffer>(*this);
    for_each_field(*staged, [&](const std::string& name, auto& field, std::size_t rows) {
      r.copy_to(p + name, {std::size_t(size), rows}, field.data(), owner);
    });
    r.check_restored(owner, [&] {
      for (Eigen::Index i = 0; i < size; ++i)
        check_values(staged->state_.col(i), staged->next_state_.col(i), staged->action_.col(i), staged->reward_(i),
                     "transition " + std::to_string(i));
    });
    restore.on_commit([this, staged, size, cursor, added] {
      *this = std::move(*staged);
      next_ = cursor;
      size_ = size;
      added_ = added;
    });
  }

  // The number of transitions saved under `prefix`, after checking that the tensors there are
  // exactly this buffer's fields, each with that many rows of this buffer's layout. Copies
  // nothing: a loader calls it on a small buffer of the saved spec before allocating the real one.
  template <class Reader>
  Eigen::Index saved_size(const Reader& r, const std::string& prefix) const {
    const std::string p = prefix.empty() ? "" : prefix + "/";
    const std::string owner = "replay buffer '" + prefix + "'";
    const auto size = r.template scalar<std::int64_t>(p + "size", owner);
    if (size < 0) r.fail(owner + ": size " + std::to_string(size) + " is negative");
    std::set<std::string> expected{p + "cursor", p + "size", p + "added", p + "capacity"};
    for_each_field(*this, [&](const std::string& name, const auto& field, std::size_t rows) {
      using Scalar = typename std::decay_t<decltype(field)>::Scalar;
      r.template check_tensor<Scalar>(p + name, {std::size_t(size), rows}, owner);
      expected.insert(p + name);
    });
    for (const std::string& name : prefix.empty() ? r.names() : r.names_under(prefix))
      if (!expected.count(name))
        r.fail(owner + ": extra tensor '" + name + "': the buffer's observation spec has no such field");
    return Eigen::Index(size);
  }

  Eigen::Index cursor() const { return next_; }
  void set_cursor(Eigen::Index next, Eigen::Index size, long long added) {
    check_counters(next, size, added);
    next_ = next;
    size_ = size;
    added_ = added;
  }

 private:
  // Calls f(name, field, rows per transition) for every stored field of `self` (const or not).
  template <class Self, class F>
  static void for_each_field(Self& self, F&& f) {
    f("state", self.state_, std::size_t(self.spec_.state_dim));
    f("next_state", self.next_state_, std::size_t(self.spec_.state_dim));
    for (std::size_t c = 0; c < self.image_.size(); ++c) {
      f("image" + std::to_string(c), self.image_[c], std::size_t(self.image_[c].rows()));
      f("next_image" + std::to_string(c), self.next_image_[c], std::size_t(self.next_image_[c].rows()));
    }
    f("action", self.action_, std::size_t(self.action_dim_));
    f("reward", self.reward_, 1);
    f("terminated", self.terminated_, 1);
    f("truncated", self.truncated_, 1);
    f("intervened", self.intervened_, 1);
  }

  // The values of every stored transition are finite: add() and a restore both check them here.
  // `where` names the transition in errors.
  template <class State, class Action>
  static void check_values(const State& state, const State& next_state, const Action& action, double reward,
                           const std::string& where) {
    const auto fail = [&](const std::string& what) { throw std::invalid_argument(where + ": " + what + " contains NaN or Inf"); };
    if (!state.allFinite()) fail("observation state");
    if (!next_state.allFinite()) fail("next observation state");
    if (!action.allFinite()) fail("action");
    if (!std::isfinite(reward)) fail("reward (" + std::to_string(reward) + ")");
  }
  // The ring's counters: set_cursor() and a restore both check them here.
  void check_counters(long long cursor, long long size, long long added) const {
    if (size < 0 || size > capacity() || cursor < 0 || cursor >= capacity())
      throw std::invalid_argument("size " + std::to_string(size) + " or cursor " + std::to_string(cursor) +
                                  " does not fit capacity " + std::to_string(capacity()));
    if (added < size) throw std::invalid_argument("added " + std::to_string(added) + " is below size " + std::to_string(size));
    if (added > size && size != capacity())
      throw std::invalid_argument("added " + std::to_string(added) + " exceeds size " + std::to_string(size) +
                                  " of a ring that is not full (capacity " + std::to_string(capacity()) + ")");
  }

  void check(const Observation& o, const char* what) const {
    if (o.state.size() != spec_.state_dim)
      throw std::invalid_argument(std::string("ReplayBuffer: ") + what + " has " + std::to_string(o.state.size()) +
                                  " state entries, expected " + std::to_string(spec_.state_dim));
    if (o.images.size() != spec_.cameras.size())
      throw std::invalid_argument(std::string("ReplayBuffer: ") + what + " has " + std::to_string(o.images.size()) +
                                  " images, expected " + std::to_string(spec_.cameras.size()));
    for (std::size_t c = 0; c < o.images.size(); ++c)
      if (static_cast<int>(o.images[c].size()) != spec_.cameras[c].pixels())
        throw std::invalid_argument(std::string("ReplayBuffer: ") + what + " camera '" + spec_.cameras[c].name +
                                    "' has " + std::to_string(o.images[c].size()) + " bytes, expected " +
                                    std::to_string(spec_.cameras[c].pixels()));
  }

  ObservationSpec spec_;
  int action_dim_ = 0;
  Eigen::MatrixXf state_, next_state_, action_;
  std::vector<ByteMatrix> image_, next_image_;
  Eigen::VectorXf reward_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1> terminated_, truncated_, intervened_;
  Eigen::Index next_ = 0, size_ = 0;
  long long added_ = 0;
};

// RLPD's symmetric sampling: half the batch from the online buffer, half from the demonstration
// buffer. If one of them is empty the other fills the whole batch. With online_begin > 0 the online
// half comes from the online buffer's rows [online_begin, size()) only (none yet: as if it were empty).
template <class T>
void sample_symmetric(const ReplayBuffer& online, const ReplayBuffer& demo, Batch<T>& batch, std::mt19937_64& rng,
                      Eigen::Index online_begin = 0) {
  const Eigen::Index n = batch.size();
  Eigen::Index from_online = n / 2;
  if (demo.empty()) from_online = n;
  if (online.size() <= online_begin) from_online = 0;
  online.sample_into(batch, 0, from_online, rng, online_begin);
  demo.sample_into(batch, from_online, n - from_online, rng);
  batch.demo_begin = from_online;
}

}  // namespace cider
