#pragma once
// Random-crop augmentation for image batches: each image (one column, C-order C x H x W) is
// padded by `pad` pixels with edge replication and cropped back to H x W at a random offset,
// the same offset for all channels of a sample. Applied inside the update, per sample.

#include "cider/core/params.hpp"

#include <algorithm>
#include <random>

namespace cider {

template <class T>
class RandomCrop {
 public:
  RandomCrop(int channels, int height, int width, int pad) : c_(channels), h_(height), w_(width), pad_(pad) {
    if (pad < 0) throw std::invalid_argument("RandomCrop: pad must be non-negative");
  }

  // Shifts every column of images (C*H*W x batch) in place.
  void apply(Matrix<T>& images, std::mt19937_64& rng) {
    if (pad_ == 0) return;
    if (images.rows() != Eigen::Index(c_) * h_ * w_)
      throw std::invalid_argument("RandomCrop: images have " + std::to_string(images.rows()) + " rows, expected C*H*W = " +
                                  std::to_string(c_ * h_ * w_));
    std::uniform_int_distribution<int> shift(-pad_, pad_);
    scratch_.resize(images.rows());
    for (Eigen::Index b = 0; b < images.cols(); ++b) {
      const int dy = shift(rng), dx = shift(rng);
      apply_shift(images.col(b), dy, dx);
    }
  }

  // Output pixel (y, x) takes input pixel (clamp(y + dy), clamp(x + dx)).
  template <class Column>
  void apply_shift(Column&& column, int dy, int dx) {
    scratch_ = column;
    for (int ch = 0; ch < c_; ++ch)
      for (int y = 0; y < h_; ++y) {
        const int sy = std::clamp(y + dy, 0, h_ - 1);
        for (int x = 0; x < w_; ++x) {
          const int sx = std::clamp(x + dx, 0, w_ - 1);
          column((ch * h_ + y) * w_ + x) = scratch_((ch * h_ + sy) * w_ + sx);
        }
      }
  }

 private:
  int c_, h_, w_, pad_;
  VectorX<T> scratch_;
};

}  // namespace cider
