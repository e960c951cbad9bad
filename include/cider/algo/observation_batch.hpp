#pragma once
// Observations gathered column by column from replay buffers or archives, ready for an encoder:
// states as stored, images scaled to [0, 1], and optionally the stored actions. The one type every
// place that batches stored observations uses (distillation, DisCoRL, EWC's Fisher estimate, the
// teacher cache, the offline baselines, the critic check); for_each_chunk runs a policy over a whole
// buffer with it, for_each_feature_chunk the encoder alone.

#include "cider/autodiff/tape.hpp"
#include "cider/core/env.hpp"
#include "cider/data/replay_buffer.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"

#include <algorithm>
#include <vector>

namespace cider {

template <class T>
struct ObservationBatch {
  Matrix<T> state, action;  // action has 0 rows unless resize() was given an action size
  std::vector<Matrix<T>> images;
  std::vector<Var<T>> image_vars;

  void resize(const ObservationSpec& spec, Eigen::Index n, int action_dim = 0) {
    state.resize(spec.state_dim, n);
    action.resize(action_dim, n);
    images.resize(spec.cameras.size());
    for (std::size_t c = 0; c < images.size(); ++c) images[c].resize(spec.cameras[c].pixels(), n);
  }
  // Column j becomes stored transition i of `from` (and its action, if the batch keeps actions).
  void set(const ReplayBuffer& from, Eigen::Index j, Eigen::Index i) {
    from.copy_observation_into(state, images, j, i);
    if (action.rows() > 0) action.col(j) = from.actions().col(i).template cast<T>();
  }
  // Encoder features of the batch on tape t.
  template <class Store>
  Var<T> features(Tape<T>& t, const Encoder<T>& encoder, Store& store) {
    image_vars.resize(images.size());
    for (std::size_t c = 0; c < images.size(); ++c) image_vars[c] = t.view(images[c].data(), images[c].rows(), images[c].cols());
    return encoder.forward(t, store, t.view(state.data(), state.rows(), state.cols()), image_vars);
  }
};

// Runs the encoder over every observation of `buf` in chunks of `chunk` columns, the batch keeping
// the stored actions too when action_dim > 0: f(tape, features, first column) once per chunk.
template <class T, class F>
void for_each_feature_chunk(const Encoder<T>& encoder, const ParamStore<T>& store, const ReplayBuffer& buf, Eigen::Index chunk,
                            ObservationBatch<T>& batch, int action_dim, F&& f) {
  Tape<T> tape;
  for (Eigen::Index start = 0; start < buf.size(); start += chunk) {
    const Eigen::Index n = std::min(chunk, buf.size() - start);
    batch.resize(buf.spec(), n, action_dim);
    for (Eigen::Index j = 0; j < n; ++j) batch.set(buf, j, start + j);
    tape.reset();
    f(tape, batch.features(tape, encoder, store), start);
  }
}

// Runs encoder + policy over every observation of `buf` in chunks of `chunk` columns:
// f(tape, outputs, first column) once per chunk.
template <class T, class F>
void for_each_chunk(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, const ParamStore<T>& store, const ReplayBuffer& buf,
                    Eigen::Index chunk, ObservationBatch<T>& batch, F&& f) {
  for_each_feature_chunk(encoder, store, buf, chunk, batch, 0,
                         [&](Tape<T>& tape, const Var<T>& z, Eigen::Index start) { f(tape, policy.forward(tape, store, z), start); });
}

}  // namespace cider
