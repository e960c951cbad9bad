#pragma once
// Observation encoder, the shared adapter of actor and critic. With cameras: per camera a spatial
// learned embedding -> Linear(image_features) -> LayerNorm -> tanh, and the state (proprio) through
// Linear(state_features) -> LayerNorm -> tanh, all concatenated. Without cameras: a state trunk
// Linear(trunk_features) -> LayerNorm -> tanh. A width of 0 passes the state through unchanged
// (no parameters). Images enter as (C*H*W x batch) in [0, 1].

#include "cider/core/env.hpp"
#include "cider/nn/mlp.hpp"
#include "cider/nn/spatial_embedding.hpp"

#include <vector>

namespace cider {

struct EncoderConfig {
  int state_dim = 0;
  std::vector<CameraSpec> cameras;
  int state_features = 64;
  int trunk_features = 256;
  int image_features = 256;
  int num_masks = 8;
};

template <class T>
class Encoder {
 public:
  Encoder() = default;
  Encoder(ParamStore<T>& store, const std::string& group, const EncoderConfig& config, std::mt19937_64& rng)
      : config_(config) {
    if (config.state_dim <= 0 && config.cameras.empty())
      throw std::invalid_argument("Encoder: needs a state vector or at least one camera");
    store.group(group);  // exists even when the encoder has no parameters, so routing can name it
    const int width = config.cameras.empty() ? config.trunk_features : config.state_features;
    if (width < 0) throw std::invalid_argument("Encoder: state width must be non-negative");
    const MlpConfig block{width > 0 ? std::vector<int>{width} : std::vector<int>{}, true, Activation::Tanh, 0};
    if (config.state_dim > 0) state_ = Mlp<T>(store, group, "state", config.state_dim, block, rng);
    for (std::size_t i = 0; i < config.cameras.size(); ++i) {
      const CameraSpec& c = config.cameras[i];
      const std::string name = "camera" + std::to_string(i);
      embeddings_.emplace_back(store, group, name + ".embedding", c.channels, c.height, c.width, config.num_masks, rng);
      const MlpConfig proj{{config.image_features}, true, Activation::Tanh, 0};
      projections_.emplace_back(store, group, name + ".projection", embeddings_.back().out_features(), proj, rng);
    }
  }

  // state: (state_dim x batch); images: one (C*H*W x batch) variable per camera.
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> state, const std::vector<Var<T>>& images = {}) const {
    if (images.size() != embeddings_.size())
      throw std::invalid_argument("Encoder: got " + std::to_string(images.size()) + " images, configured for " +
                                  std::to_string(embeddings_.size()) + " cameras");
    Var<T> out{};
    bool first = true;
    auto append = [&](Var<T> part) {
      out = first ? part : concat_rows({out, part});
      first = false;
    };
    if (config_.state_dim > 0) append(state_.forward(tape, store, state));
    for (std::size_t i = 0; i < images.size(); ++i)
      append(projections_[i].forward(tape, store, embeddings_[i].forward(tape, store, images[i])));
    return out;
  }

  int out_features() const {
    int n = config_.state_dim > 0 ? state_.out_features() : 0;
    for (const auto& p : projections_) n += p.out_features();
    return n;
  }
  const EncoderConfig& config() const { return config_; }

 private:
  EncoderConfig config_;
  Mlp<T> state_;
  std::vector<SpatialEmbedding<T>> embeddings_;
  std::vector<Mlp<T>> projections_;
};

}  // namespace cider
