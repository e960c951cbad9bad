#pragma once
// Observation encoder, the shared adapter of actor and critic. With cameras: per camera a
// SpatialAdapter (spatial learned embedding -> Linear(image_features) -> LayerNorm -> tanh), and
// the state (proprio) through Linear(state_features) -> LayerNorm -> tanh, all concatenated
// (state first, then the cameras in order). With a backbone configured, every camera's image goes
// through one shared convolutional Backbone first and its adapter reads the feature map (the
// paper's visuomotor encoder); without, the adapters read the raw images. Without cameras: a state
// trunk Linear(trunk_features) -> LayerNorm -> tanh. A width of 0 passes the state through
// unchanged (no parameters). Images enter as (C*H*W x batch) in [0, 1]. Every parameter,
// backbone's included, lives in the encoder's group (so the router and targets see them; a
// frozen backbone's are constants on every tape).

#include "cider/core/env.hpp"
#include "cider/nn/backbone.hpp"
#include "cider/nn/mlp.hpp"
#include "cider/nn/spatial_embedding.hpp"

#include <optional>
#include <vector>

namespace cider {

struct EncoderConfig {
  int state_dim = 0;
  std::vector<CameraSpec> cameras;
  int state_features = 64;
  int trunk_features = 256;
  int image_features = 256;
  int num_masks = 8;
  std::optional<BackboneConfig> backbone;  // unset: the adapters read the raw images
};

template <class T>
class Encoder {
 public:
  Encoder() = default;
  Encoder(ParamStore<T>& store, const std::string& group, const EncoderConfig& config, std::mt19937_64& rng)
      : config_(config) {
    if (config.state_dim <= 0 && config.cameras.empty())
      throw std::invalid_argument("Encoder: needs a state vector or at least one camera");
    if (config.backbone && config.cameras.empty()) throw std::invalid_argument("Encoder: a backbone needs at least one camera");
    store.group(group);  // exists even when the encoder has no parameters, so routing can name it
    const int width = config.cameras.empty() ? config.trunk_features : config.state_features;
    if (width < 0) throw std::invalid_argument("Encoder: state width must be non-negative");
    const MlpConfig block{width > 0 ? std::vector<int>{width} : std::vector<int>{}, true, Activation::Tanh, 0};
    if (config.state_dim > 0) state_ = Mlp<T>(store, group, "state", config.state_dim, block, rng);
    if (config.backbone) backbone_ = Backbone<T>(store, group, "backbone", *config.backbone, rng);
    for (std::size_t i = 0; i < config.cameras.size(); ++i) {
      const ImageShape image = image_shape(i);
      if (config.backbone && image.channels != config.backbone->in_channels)
        throw std::invalid_argument("Encoder: camera '" + config.cameras[i].name + "' has " + std::to_string(image.channels) +
                                    " channels, the backbone expects " + std::to_string(config.backbone->in_channels));
      const ImageShape features = config.backbone ? backbone_.output_shape(image) : image;
      adapters_.emplace_back(store, group, "camera" + std::to_string(i), features, config.num_masks, config.image_features, rng);
    }
  }

  // state: (state_dim x batch); images: one (C*H*W x batch) variable per camera.
  template <class Store>
  Var<T> forward(Tape<T>& tape, Store& store, Var<T> state, const std::vector<Var<T>>& images = {}) const {
    if (images.size() != adapters_.size())
      throw std::invalid_argument("Encoder: got " + std::to_string(images.size()) + " images, configured for " +
                                  std::to_string(adapters_.size()) + " cameras");
    Var<T> out{};
    bool first = true;
    auto append = [&](Var<T> part) {
      out = first ? part : concat_rows({out, part});
      first = false;
    };
    if (config_.state_dim > 0) append(state_.forward(tape, store, state));
    for (std::size_t i = 0; i < images.size(); ++i) {
      const Var<T> features = config_.backbone ? backbone_.forward(tape, store, images[i], image_shape(i)) : images[i];
      append(adapters_[i].forward(tape, store, features));
    }
    return out;
  }

  int out_features() const {
    int n = config_.state_dim > 0 ? state_.out_features() : 0;
    for (const auto& a : adapters_) n += a.out_features();
    return n;
  }
  const EncoderConfig& config() const { return config_; }

 private:
  ImageShape image_shape(std::size_t camera) const {
    const CameraSpec& c = config_.cameras[camera];
    return {c.channels, c.height, c.width};
  }

  EncoderConfig config_;
  Mlp<T> state_;
  Backbone<T> backbone_;
  std::vector<SpatialAdapter<T>> adapters_;
};

}  // namespace cider
