#pragma once
// Operations on image batches for convolutional backbones: conv2d, group_norm (optionally fused
// with ReLU), add_relu (the end of a residual block, relu(a + b) in one node), avg_pool2d and
// global_avg_pool. Plain ReLU and a plain residual add are the existing relu() and operator+ of
// ops.hpp (a residual adds two maps of one shape).
//
// Layout contract (the one spatial_embedding in fused.hpp reads): a batch of B images (or feature
// maps) of C channels, H rows and W columns is one (C*H*W) x B column-major matrix; column b is
// image b, channel-major, entry c*H*W + y*W + x. The shape (C, H, W) is passed with each op as an
// ImageShape and checked against the matrix's rows; a mismatch throws std::invalid_argument
// naming the op and the shapes. Every op handles batch 1 (act()) like any other batch, and each
// image's result does not depend on the other images (up to rounding: the alignment of Eigen's
// vectorised sums and the chunking of the GEMMs differ with the batch).
//
// conv2d is im2col + the tape's Gemm (so it runs cider's AVX-512 / AVX2 kernels where the CPU has
// them), over chunks of whole images whose im2col block stays near the L2 cache
// (kConvChunkBytes): per chunk, col (pixels of the chunk x C_in K K) times W^T gives a
// (pixels x C_out) block, copied into the channel-major output with the bias. An image of at least
// kDirectPixels output pixels is a chunk of its own, whose GEMM block is its output: no copy. The block, the
// GEMM's output block and the backward pass's column gradient live in the node's aux, aux2 and
// scratch matrices, so a graph of fixed shapes rebuilt on a tape allocates nothing after warm-up.
// The backward pass rebuilds each chunk's im2col block from the input instead of keeping every
// chunk (at batch 256 that would be hundreds of MB for a small backbone). Stride-1 convolutions
// with "same" padding build each tap of col as one contiguous copy of an input channel, stride-2
// convolutions of kernels above 1 onto half the (even) size as one contiguous copy of one of its
// four polyphase components (split once per chunk); other geometries, 1x1 stride-2 shortcuts
// included, go row by row. Measured on bench_conv's
// backbone (batch 256, one Zen 4 core): the GEMMs take about half of the time; for 16 or 32
// output channels they run at 100-140 GFLOP/s, because packing the im2col block costs about as
// much as multiplying it, for 64 and 128 at 180-200. A direct kernel (no im2col block, no
// packing) would need its own micro-kernel beside the Gemm's; it was not tried.

#include "cider/autodiff/ops.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

namespace cider {

// One image or feature map: channels x height x width.
struct ImageShape {
  int channels = 0;
  int height = 0;
  int width = 0;
  Eigen::Index pixels() const { return Eigen::Index(height) * width; }
  Eigen::Index size() const { return Eigen::Index(channels) * height * width; }
  std::string str() const { return std::to_string(channels) + "x" + std::to_string(height) + "x" + std::to_string(width); }
};

// A square convolution: out_channels filters of kernel x kernel, moved by stride, over the input
// padded by padding zeros on every side.
struct Conv2dSpec {
  int out_channels = 0;
  int kernel = 3;
  int stride = 1;
  int padding = 0;
};

// The output shape of conv2d: (H + 2 padding - kernel) / stride + 1 rows, the same for columns
// (integer division, as in PyTorch). Does not check the spec (conv2d does).
inline ImageShape conv2d_output_shape(ImageShape in, Conv2dSpec spec) {
  const int s = std::max(spec.stride, 1);
  return {spec.out_channels, (in.height + 2 * spec.padding - spec.kernel) / s + 1, (in.width + 2 * spec.padding - spec.kernel) / s + 1};
}

// The output shape of avg_pool2d (no padding): (H - kernel) / stride + 1, the same for columns.
inline ImageShape avg_pool2d_output_shape(ImageShape in, int kernel, int stride) {
  const int s = std::max(stride, 1);
  return {in.channels, (in.height - kernel) / s + 1, (in.width - kernel) / s + 1};
}

// Target size of one chunk's im2col block: whole images, at least one. Measured on the backbone of
// bench_conv (Zen 4, 1 MiB L2): 128 KiB 6% slower than 512 KiB, 256 KiB 2%, 1 MiB the same.
constexpr Eigen::Index kConvChunkBytes = Eigen::Index(512) << 10;

namespace conv_detail {

using Index = Eigen::Index;

// Four 16-bit fields packed into one of a node's two indices.
inline Index pack4(Index a, Index b, Index c, Index d) {
  return Index(std::uint64_t(a) | std::uint64_t(b) << 16 | std::uint64_t(c) << 32 | std::uint64_t(d) << 48);
}
inline Index field(Index packed, int i) { return Index((std::uint64_t(packed) >> (16 * i)) & 0xffff); }
constexpr Index kMaxField = 0xffff;

// A convolution's geometry, kept in the node's index[0] (C, H, W, K) and index[1] (stride,
// padding, C_out, bias flag).
struct Geometry {
  Index c, h, w, k, s, p, co;
  bool bias;
  Index ho, wo;
  Index hw() const { return h * w; }
  Index hwo() const { return ho * wo; }
  Index patch() const { return c * k * k; }  // im2col columns: (c K + ky) K + kx
  static Geometry of(const Index* idx) {
    Geometry g{field(idx[0], 0), field(idx[0], 1), field(idx[0], 2), field(idx[0], 3), field(idx[1], 0), field(idx[1], 1),
               field(idx[1], 2), field(idx[1], 3) != 0, 0, 0};
    g.ho = (g.h + 2 * g.p - g.k) / g.s + 1;
    g.wo = (g.w + 2 * g.p - g.k) / g.s + 1;
    return g;
  }
  // Images of kDirectPixels output pixels or more go one at a time, straight between the GEMM and
  // the output (an image's output, HWo x C_out column-major, is one GEMM block): no copies.
  bool direct() const { return hwo() >= kDirectPixels; }
  // Images per chunk: one if direct, else as many as make an im2col block of about kConvChunkBytes.
  template <class T>
  Index chunk(Index batch) const {
    if (direct()) return 1;
    const Index per_image = hwo() * patch() * Index(sizeof(T));
    return std::max<Index>(1, std::min<Index>(batch, kConvChunkBytes / std::max<Index>(per_image, 1)));
  }
  // Measured on bench_conv's backbone: 256 is 3.5% faster forward than never direct; 64 and 1024
  // are within 1% of 256.
  static constexpr Index kDirectPixels = 256;
};

// Output columns [lo, hi) whose input column ox s + kx - p lies inside [0, W).
inline void valid_range(const Geometry& g, Index kx, Index& lo, Index& hi) {
  const Index first = g.p - kx;  // ox s >= first
  lo = first > 0 ? (first + g.s - 1) / g.s : 0;
  const Index last = g.w - 1 + g.p - kx;  // ox s <= last
  hi = last < 0 ? 0 : std::min(g.wo, last / g.s + 1);
  lo = std::min(lo, hi);
}

// Shifted copies of an h x w image: block[q] for q = oy w + ox is image pixel (oy + dy, ox + dx),
// or 0 outside the image. In flat indices that is image[q + dy w + dx]: one contiguous run, but for
// the -dx first or dx last columns of each row, which wrap around to the neighbouring row and read
// 0 instead. Every tap of a stride-1 convolution with "same" padding (2p = K - 1, so the output has
// the input's size) is such a copy of one input channel, with (dy, dx) = (ky - p, kx - p); every
// tap of a stride-2 convolution whose output is half the (even) input is such a copy of one of the
// input channel's four polyphase components (the pixels of even or odd rows and columns).
struct Shift {
  Index h, w, dy, dx;
  Index offset() const { return dy * w + dx; }
  // The flat range [q0, q1) whose source row is inside the image (and whose source index is).
  void range(Index& q0, Index& q1) const {
    q0 = std::max<Index>(std::max<Index>(0, -dy) * w, -offset());
    q1 = std::min<Index>(std::min<Index>(h, h - dy) * w, h * w - offset());
    q1 = std::max(q0, q1);
  }
  // Sets the wrapped-around columns of every row of block to 0.
  template <class T>
  void zero_wrapped(T* block) const {
    const Index lo = dx < 0 ? 0 : std::max<Index>(w - dx, 0), hi = dx < 0 ? std::min(-dx, w) : w;
    if (dx != 0)
      for (Index oy = 0; oy < h; ++oy)
        for (Index ox = lo; ox < hi; ++ox) block[oy * w + ox] = T(0);
  }
  template <class T>
  void copy(const T* image, T* block) const {
    Index q0, q1;
    range(q0, q1);
    const Index off = offset();  // indices, not a shifted pointer: it may point before the buffer
    for (Index q = 0; q < q0; ++q) block[q] = T(0);
    for (Index q = q0; q < q1; ++q) block[q] = image[q + off];
    for (Index q = q1; q < h * w; ++q) block[q] = T(0);
    zero_wrapped(block);
  }
  // The transpose of copy: adds block onto the pixels it would be copied from (block is scratch:
  // its wrapped-around entries are zeroed first).
  template <class T>
  void add_back(T* block, T* image) const {
    Index q0, q1;
    range(q0, q1);
    zero_wrapped(block);
    const Index off = offset();
    for (Index q = q0; q < q1; ++q) image[q + off] += block[q];
  }
};

// Floor division by 2 and the remainder in {0, 1}.
inline Index floor_half(Index v) { return v >= 0 ? v / 2 : -((1 - v) / 2); }

enum class Im2colPath { same_stride1, polyphase, rows };

inline Im2colPath im2col_path(const Geometry& g) {
  if (g.s == 1 && g.wo == g.w && g.ho == g.h) return Im2colPath::same_stride1;
  // A 1x1 kernel reads one component: picking it out row by row moves a quarter of what
  // splitting all four does (bench_backbone's shortcuts).
  if (g.s == 2 && g.k > 1 && g.h == 2 * g.ho && g.w == 2 * g.wo) return Im2colPath::polyphase;
  return Im2colPath::rows;
}

// The shift of tap (ky, kx) on the same_stride1 and polyphase paths, and (polyphase) which of the
// four components (2 row parity + column parity) it reads.
inline Shift tap_shift(const Geometry& g, Index ky, Index kx, Index& component) {
  const Index sy = ky - g.p, sx = kx - g.p;
  if (g.s == 1) {
    component = 0;
    return {g.h, g.w, sy, sx};
  }
  const Index dy = floor_half(sy), dx = floor_half(sx);
  component = (sy - 2 * dy) * 2 + (sx - 2 * dx);
  return {g.ho, g.wo, dy, dx};
}

// The polyphase components of images [0, nb) at x: phases[((i C + c) 4 + 2 ry + rx) HWo + oy Wo + ox]
// = x[i, c, 2 oy + ry, 2 ox + rx] (polyphase path: H = 2 Ho, W = 2 Wo).
template <class T>
void split_phases(const Geometry& g, const T* x, Index nb, T* phases) {
  const Index hwo = g.hwo();
  for (Index ic = 0; ic < nb * g.c; ++ic) {
    const T* img = x + ic * g.hw();
    T* ph = phases + ic * 4 * hwo;
    for (Index y = 0; y < g.h; ++y) {
      const T* row = img + y * g.w;
      T* even = ph + (y & 1) * 2 * hwo + (y / 2) * g.wo;
      T* odd = even + hwo;
      for (Index j = 0; j < g.wo; ++j) {
        even[j] = row[2 * j];
        odd[j] = row[2 * j + 1];
      }
    }
  }
}

// The transpose of split_phases: adds the components onto the pixels of dx (assign: writes them).
template <class T>
void merge_phases(const Geometry& g, const T* phases, Index nb, T* dx, bool assign) {
  const Index hwo = g.hwo();
  for (Index ic = 0; ic < nb * g.c; ++ic) {
    T* img = dx + ic * g.hw();
    const T* ph = phases + ic * 4 * hwo;
    for (Index y = 0; y < g.h; ++y) {
      T* row = img + y * g.w;
      const T* even = ph + (y & 1) * 2 * hwo + (y / 2) * g.wo;
      const T* odd = even + hwo;
      if (assign)
        for (Index j = 0; j < g.wo; ++j) {
          row[2 * j] = even[j];
          row[2 * j + 1] = odd[j];
        }
      else
        for (Index j = 0; j < g.wo; ++j) {
          row[2 * j] += even[j];
          row[2 * j + 1] += odd[j];
        }
    }
  }
}

// im2col of images [0, nb) starting at x: col (nb HWo x C K K, leading dimension ld) gets, in
// row i HWo + oy Wo + ox and column (c K + ky) K + kx, input pixel (c, oy s + ky - p, ox s + kx - p)
// of image i, or 0 in the padding. The polyphase path needs phases (nb C H W entries of scratch).
template <class T>
void im2col(const Geometry& g, const T* x, Index nb, T* col, Index ld, T* phases) {
  const Index chw = g.c * g.hw(), hwo = g.hwo();
  const Im2colPath path = im2col_path(g);
  if (path == Im2colPath::polyphase) split_phases(g, x, nb, phases);
  for (Index c = 0; c < g.c; ++c)
    for (Index ky = 0; ky < g.k; ++ky)
      for (Index kx = 0; kx < g.k; ++kx) {
        T* dst = col + ((c * g.k + ky) * g.k + kx) * ld;
        if (path != Im2colPath::rows) {
          Index component;
          const Shift shift = tap_shift(g, ky, kx, component);
          for (Index i = 0; i < nb; ++i) {
            const T* src = path == Im2colPath::polyphase ? phases + ((i * g.c + c) * 4 + component) * hwo : x + i * chw + c * g.hw();
            shift.copy(src, dst + i * hwo);
          }
          continue;
        }
        Index lo, hi;
        valid_range(g, kx, lo, hi);
        for (Index i = 0; i < nb; ++i) {
          const T* src = x + i * chw + c * g.hw();
          for (Index oy = 0; oy < g.ho; ++oy) {
            T* d = dst + i * hwo + oy * g.wo;
            const Index iy = oy * g.s + ky - g.p;
            if (iy < 0 || iy >= g.h) {
              for (Index ox = 0; ox < g.wo; ++ox) d[ox] = T(0);
              continue;
            }
            const T* row = src + iy * g.w;  // row[ox s + kx - p] is the input pixel
            const Index dx = kx - g.p;
            for (Index ox = 0; ox < lo; ++ox) d[ox] = T(0);
            for (Index ox = lo; ox < hi; ++ox) d[ox] = row[ox * g.s + dx];
            for (Index ox = hi; ox < g.wo; ++ox) d[ox] = T(0);
          }
        }
      }
}

// The transpose of im2col: adds each entry of col to the input pixel it was copied from, or with
// assign, overwrites dx's images [0, nb) with the sums. col is scratch (the same_stride1 and
// polyphase paths zero its padding entries); the polyphase path needs phases (nb C H W entries of
// scratch other than col). With assign, the same_stride1 path lets the centre tap (which covers
// every pixel once) write and the polyphase path writes the merged components: no zeroing pass.
template <class T>
void col2im(const Geometry& g, T* col, Index ld, Index nb, T* dx, T* phases, bool assign) {
  const Index chw = g.c * g.hw(), hwo = g.hwo();
  const Im2colPath path = im2col_path(g);
  if (path == Im2colPath::polyphase) std::fill(phases, phases + nb * chw, T(0));
  else if (path == Im2colPath::rows && assign)
    for (Index i = 0; i < nb; ++i) std::fill(dx + i * chw, dx + (i + 1) * chw, T(0));
  const bool centre_first = path == Im2colPath::same_stride1 && assign;
  for (Index c = 0; c < g.c; ++c) {
    if (centre_first) {  // ky = kx = p: shift 0
      const T* src = col + ((c * g.k + g.p) * g.k + g.p) * ld;
      for (Index i = 0; i < nb; ++i) std::copy(src + i * hwo, src + (i + 1) * hwo, dx + i * chw + c * g.hw());
    }
    for (Index ky = 0; ky < g.k; ++ky)
      for (Index kx = 0; kx < g.k; ++kx) {
        if (centre_first && ky == g.p && kx == g.p) continue;
        T* src = col + ((c * g.k + ky) * g.k + kx) * ld;
        if (path != Im2colPath::rows) {
          Index component;
          const Shift shift = tap_shift(g, ky, kx, component);
          for (Index i = 0; i < nb; ++i) {
            T* dst = path == Im2colPath::polyphase ? phases + ((i * g.c + c) * 4 + component) * hwo : dx + i * chw + c * g.hw();
            shift.add_back(src + i * hwo, dst);
          }
          continue;
        }
        Index lo, hi;
        valid_range(g, kx, lo, hi);
        for (Index i = 0; i < nb; ++i) {
          T* img = dx + i * chw + c * g.hw();
          for (Index oy = 0; oy < g.ho; ++oy) {
            const Index iy = oy * g.s + ky - g.p;
            if (iy < 0 || iy >= g.h) continue;
            const T* s = src + i * hwo + oy * g.wo;
            T* row = img + iy * g.w;
            const Index dx = kx - g.p;
            for (Index ox = lo; ox < hi; ++ox) row[ox * g.s + dx] += s[ox];
          }
        }
      }
  }
  if (path == Im2colPath::polyphase) merge_phases(g, phases, nb, dx, assign);
}

// The node's buffers: aux holds a chunk's im2col block (and, in the backward pass of the
// polyphase path, the components' gradient once the block is used), scratch the polyphase
// components (forward) and the block's gradient (backward); both are flat, of the same size in
// both passes, so they keep their storage.
inline Index conv_buffer_size(const Geometry& g, Index chunk) {
  const Index block = chunk * g.hwo() * g.patch();
  return im2col_path(g) == Im2colPath::polyphase ? std::max(block, chunk * g.c * g.hw()) : block;
}

template <class T>
void conv2d_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  using ConstMap = typename Tape<T>::ConstMap;
  const Geometry g = Geometry::of(n.index);
  const int x = n.inputs[0], w = n.inputs[1];
  const Index batch = n.cols, hwo = g.hwo(), patch = g.patch(), chw = g.c * g.hw(), chunk = g.chunk<T>(batch);
  const auto dy = t.grad_in(n);
  if (g.bias)  // db[co] = sum over images and pixels of dY
    t.accumulate_with(n.inputs[2], [&](Map db, bool assign) {
      if (assign) db.setZero();
      for (Index b = 0; b < batch; ++b)
        for (Index co = 0; co < g.co; ++co) db(co, 0) += dy.col(b).segment(co * hwo, hwo).sum();
    });
  const bool want_x = t.wants_grad(x), want_w = t.wants_grad(w);
  if (!want_x && !want_w) return;
  const auto xv = t.value(x);
  const auto wv = t.value(w);
  const bool direct = g.direct(), polyphase = im2col_path(g) == Im2colPath::polyphase;
  const Index buffer = conv_buffer_size(g, chunk);
  n.aux.resize(buffer, 1);
  if (want_x || polyphase) n.scratch.resize(buffer, 1);
  if (!direct) n.aux2.resize(chunk * hwo, g.co);
  auto pass = [&](Map* dw, bool assign_w, Map* dx, bool assign_x) {
    for (Index b0 = 0; b0 < batch; b0 += chunk) {
      const Index nb = std::min(chunk, batch - b0), rows = nb * hwo;
      // dY of the chunk, (image, pixel) x channel: the image's own gradient if direct
      const T* dyc = dy.col(b0).data();
      if (!direct) {
        Map gathered(n.aux2.data(), rows, g.co);
        for (Index i = 0; i < nb; ++i)
          for (Index co = 0; co < g.co; ++co) gathered.col(co).segment(i * hwo, hwo) = dy.col(b0 + i).segment(co * hwo, hwo);
        dyc = gathered.data();
      }
      if (dw) {  // dW += dYc^T col
        im2col(g, xv.data() + b0 * chw, nb, n.aux.data(), rows, n.scratch.data());
        t.gemm().run(*dw, ConstMap(dyc, rows, g.co), true, ConstMap(n.aux.data(), rows, patch), false, !assign_w || b0 > 0);
      }
      if (dx) {  // dcol = dYc W, added back onto the pixels
        t.gemm().run(Map(n.scratch.data(), rows, patch), ConstMap(dyc, rows, g.co), false, wv, false, false);
        col2im(g, n.scratch.data(), rows, nb, dx->data() + b0 * chw, n.aux.data(), assign_x);
      }
    }
  };
  auto with_x = [&](Map* dw, bool assign_w) {
    if (want_x) t.accumulate_with(x, [&](Map dx, bool assign_x) { pass(dw, assign_w, &dx, assign_x); });
    else pass(dw, assign_w, nullptr, false);
  };
  if (want_w) t.accumulate_with(w, [&](Map dw, bool assign_w) { with_x(&dw, assign_w); });
  else with_x(nullptr, false);
}

template <class T>
void check_image(Tape<T>& t, Var<T> x, ImageShape s, const char* op) {
  t.check_var(x, op);
  if (s.channels <= 0 || s.height <= 0 || s.width <= 0)
    throw std::invalid_argument(std::string(op) + ": image shape " + s.str() + " must be positive");
  if (x.rows() != s.size())
    throw std::invalid_argument(std::string(op) + ": input " + t.shape(x.id) + " does not hold images of " + s.str() + " (" +
                                std::to_string(s.size()) + " rows x batch)");
}

template <class T>
Var<T> conv2d(Var<T> x, Var<T> w, const Var<T>* b, ImageShape in, Conv2dSpec spec) {
  Tape<T>& t = *x.tape;
  const char* op = "conv2d";
  check_image(t, x, in, op);
  t.check_var(w, op);
  if (b) t.check_var(*b, op);
  auto fail = [&](const std::string& why) {  // the message is built only on failure: no allocation otherwise
    throw std::invalid_argument(std::string(op) + ": input " + t.shape(x.id) + " of images " + in.str() + ", kernel " +
                                std::to_string(spec.kernel) + ", stride " + std::to_string(spec.stride) + ", padding " +
                                std::to_string(spec.padding) + ", " + std::to_string(spec.out_channels) +
                                " output channels: " + why);
  };
  if (spec.out_channels <= 0 || spec.kernel <= 0 || spec.stride <= 0 || spec.padding < 0)
    fail("out_channels, kernel and stride must be positive, padding not negative");
  if (in.height + 2 * spec.padding < spec.kernel || in.width + 2 * spec.padding < spec.kernel)
    fail("the kernel is larger than the padded image");
  if (in.channels > kMaxField || in.height > kMaxField || in.width > kMaxField || spec.kernel > kMaxField ||
      spec.stride > kMaxField || spec.padding > kMaxField || spec.out_channels > kMaxField)
    fail("sizes above 65535 are not supported");
  const Index patch = Index(in.channels) * spec.kernel * spec.kernel;
  if (w.rows() != spec.out_channels || w.cols() != patch)
    fail("weight is " + t.shape(w.id) + ", expected " + std::to_string(spec.out_channels) + "x" + std::to_string(patch) +
         " (C_out x C_in*K*K)");
  if (b && (b->rows() != spec.out_channels || b->cols() != 1))
    fail("bias is " + t.shape(b->id) + ", expected " + std::to_string(spec.out_channels) + "x1");

  const ImageShape out = conv2d_output_shape(in, spec);
  const Index batch = x.cols();
  Node<T>& n = b ? t.push(out.size(), batch, &conv2d_bw<T>, {x.id, w.id, b->id}) : t.push(out.size(), batch, &conv2d_bw<T>, {x.id, w.id});
  n.index[0] = pack4(in.channels, in.height, in.width, spec.kernel);
  n.index[1] = pack4(spec.stride, spec.padding, spec.out_channels, b ? 1 : 0);
  const Geometry g = Geometry::of(n.index);
  const Index hwo = g.hwo(), chw = in.size(), chunk = g.chunk<T>(batch);
  auto y = t.out(n);
  if (batch == 0) return {&t, n.id};
  const auto xv = t.value(x);
  const auto wv = t.value(w);
  const Index buffer = conv_buffer_size(g, chunk);
  n.aux.resize(buffer, 1);
  if (im2col_path(g) == Im2colPath::polyphase) n.scratch.resize(buffer, 1);
  if (g.direct()) {  // one image at a time, the GEMM writing (or adding onto the bias in) its output
    for (Index i = 0; i < batch; ++i) {
      typename Tape<T>::Map yi(y.col(i).data(), hwo, g.co);
      if (b)
        for (Index co = 0; co < g.co; ++co) yi.col(co).setConstant(t.value(*b)(co, 0));
      im2col(g, xv.data() + i * chw, 1, n.aux.data(), hwo, n.scratch.data());
      t.gemm().run(yi, typename Tape<T>::ConstMap(n.aux.data(), hwo, patch), false, wv, true, b != nullptr);
    }
    return {&t, n.id};
  }
  n.aux2.resize(chunk * hwo, g.co);
  for (Index b0 = 0; b0 < batch; b0 += chunk) {
    const Index nb = std::min(chunk, batch - b0), rows = nb * hwo;
    im2col(g, xv.data() + b0 * chw, nb, n.aux.data(), rows, n.scratch.data());
    typename Tape<T>::Map yc(n.aux2.data(), rows, g.co);  // (image, pixel) x channel
    t.gemm().run(yc, typename Tape<T>::ConstMap(n.aux.data(), rows, patch), false, wv, true, false);
    for (Index i = 0; i < nb; ++i)
      for (Index co = 0; co < g.co; ++co) {
        auto dst = y.col(b0 + i).segment(co * hwo, hwo);
        if (b) dst = (yc.col(co).segment(i * hwo, hwo).array() + t.value(*b)(co, 0)).matrix();
        else dst = yc.col(co).segment(i * hwo, hwo);
      }
  }
  return {&t, n.id};
}

// Group norm's node: index[0] = C, index[1] = groups, index[1] bit 32 = fused ReLU; scalar[0] = eps;
// aux2 (2 groups x batch) holds each group's mean (row 2 g) and 1 / std (row 2 g + 1). The
// backward pass keeps the gradient of one group after the ReLU's mask in aux (the mask is a
// plain loop: Eigen 3.4's select() does not vectorise) and the sums for gamma and beta in scratch.
template <class T>
void group_norm_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  using ConstVec = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;
  const int x = n.inputs[0], gamma = n.inputs[1], beta = n.inputs[2];
  const Index channels = n.index[0], groups = n.index[1] & 0xffffffff;
  const bool with_relu = (n.index[1] >> 32) != 0;
  const Index hw = n.rows / channels, per_group = channels / groups, len = per_group * hw;
  const auto dy = t.grad_in(n);
  const auto yv = t.value(n.id);
  const auto xv = t.value(x);
  const auto gam = t.value(gamma);
  const bool want_x = t.wants_grad(x), want_gamma = t.wants_grad(gamma), want_beta = t.wants_grad(beta);
  n.scratch.resize(channels, 2);  // dgamma, dbeta
  n.scratch.setZero();
  if (with_relu) n.aux.resize(len, 1);
  auto pass = [&](Map* dx, bool assign) {
    for (Index b = 0; b < n.cols; ++b)
      for (Index grp = 0; grp < groups; ++grp) {
        const Index first = grp * len;
        const T mu = n.aux2(2 * grp, b), inv_std = n.aux2(2 * grp + 1, b);
        const T* g = dy.col(b).data() + first;  // the group's gradient, after the mask
        if (with_relu) {
          const T* y = yv.col(b).data() + first;
          T* m = n.aux.data();
          for (Index q = 0; q < len; ++q) m[q] = y[q] > T(0) ? g[q] : T(0);
          g = m;
        }
        T m1 = 0, m2 = 0;  // sums of gamma g and gamma g xhat over the group
        for (Index c = 0; c < per_group; ++c) {
          const ConstVec gc(g + c * hw, hw), xc(xv.col(b).data() + first + c * hw, hw);
          const T s1 = gc.sum(), s2 = (gc * (xc - mu)).sum() * inv_std;
          const T gm = gam(grp * per_group + c, 0);
          n.scratch(grp * per_group + c, 0) += s2;
          n.scratch(grp * per_group + c, 1) += s1;
          m1 += gm * s1;
          m2 += gm * s2;
        }
        if (!dx) continue;
        m1 /= T(len);
        m2 /= T(len);
        for (Index c = 0; c < per_group; ++c) {
          const T* gc = g + c * hw;
          const T* xc = xv.col(b).data() + first + c * hw;
          T* d = dx->col(b).data() + first + c * hw;
          // dx = inv_std (gamma g - m1 - xhat m2), xhat = (x - mu) inv_std
          const T a = inv_std * gam(grp * per_group + c, 0), k = inv_std * inv_std * m2, shift = -inv_std * m1 + mu * k;
          if (assign)
            for (Index q = 0; q < hw; ++q) d[q] = a * gc[q] - k * xc[q] + shift;
          else
            for (Index q = 0; q < hw; ++q) d[q] += a * gc[q] - k * xc[q] + shift;
        }
      }
  };
  if (want_x) t.accumulate_with(x, [&](Map dx, bool assign) { pass(&dx, assign); });
  else if (want_gamma || want_beta) pass(nullptr, false);
  if (want_gamma) t.accumulate(gamma, n.scratch.col(0));
  if (want_beta) t.accumulate(beta, n.scratch.col(1));
}

template <class T>
Var<T> group_norm(Var<T> x, Var<T> gamma, Var<T> beta, ImageShape s, int groups, T eps, bool with_relu, const char* op) {
  Tape<T>& t = *x.tape;
  check_image(t, x, s, op);
  t.check_var(gamma, op);
  t.check_var(beta, op);
  if (groups <= 0 || s.channels % groups != 0)
    throw std::invalid_argument(std::string(op) + ": " + std::to_string(groups) + " groups do not divide the " +
                                std::to_string(s.channels) + " channels of images " + s.str());
  if (gamma.rows() != s.channels || gamma.cols() != 1 || beta.rows() != s.channels || beta.cols() != 1)
    throw std::invalid_argument(std::string(op) + ": images " + s.str() + " need scale and bias " + std::to_string(s.channels) +
                                "x1, got " + t.shape(gamma.id) + " and " + t.shape(beta.id));
  Node<T>& n = t.push(x.rows(), x.cols(), &group_norm_bw<T>, {x.id, gamma.id, beta.id});
  n.index[0] = s.channels;
  n.index[1] = Index(groups) | (with_relu ? Index(1) << 32 : Index(0));
  n.scalar[0] = eps;
  const Index hw = s.pixels(), per_group = s.channels / groups, len = per_group * hw;
  n.aux2.resize(2 * groups, x.cols());
  const auto xv = t.value(x);
  const auto gam = t.value(gamma);
  const auto bet = t.value(beta);
  auto y = t.out(n);
  for (Index b = 0; b < x.cols(); ++b)
    for (Index grp = 0; grp < groups; ++grp) {
      const auto seg = xv.col(b).segment(grp * len, len).array();
      const T mu = seg.sum() / T(len);
      const T inv_std = T(1) / std::sqrt((seg - mu).square().sum() / T(len) + eps);
      n.aux2(2 * grp, b) = mu;
      n.aux2(2 * grp + 1, b) = inv_std;
      for (Index c = grp * per_group; c < (grp + 1) * per_group; ++c) {
        const T a = inv_std * gam(c, 0), shift = bet(c, 0) - mu * a;
        auto out = y.col(b).segment(c * hw, hw).array();
        if (with_relu) out = (xv.col(b).segment(c * hw, hw).array() * a + shift).cwiseMax(T(0));
        else out = xv.col(b).segment(c * hw, hw).array() * a + shift;
      }
    }
  return {&t, n.id};
}

// Pooling nodes: index[0] = pack4(C, H, W, kernel), index[1] = stride (global pool: kernel = 0).
template <class T>
void avg_pool2d_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  const Index c = field(n.index[0], 0), h = field(n.index[0], 1), w = field(n.index[0], 2), k = field(n.index[0], 3);
  const Index s = n.index[1], ho = (h - k) / s + 1, wo = (w - k) / s + 1;
  const T inv = T(1) / T(k * k);
  const auto dy = t.grad_in(n);
  t.accumulate_with(n.inputs[0], [&](Map dx, bool assign) {
    if (assign) dx.setZero();
    for (Index b = 0; b < n.cols; ++b)
      for (Index ch = 0; ch < c; ++ch) {
        T* img = dx.col(b).data() + ch * h * w;
        const T* g = dy.col(b).data() + ch * ho * wo;
        for (Index oy = 0; oy < ho; ++oy)
          for (Index ox = 0; ox < wo; ++ox) {
            const T v = g[oy * wo + ox] * inv;
            for (Index ky = 0; ky < k; ++ky)
              for (Index kx = 0; kx < k; ++kx) img[(oy * s + ky) * w + ox * s + kx] += v;
          }
      }
  });
}

template <class T>
void global_avg_pool_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  const Index hw = t.node(n.inputs[0]).rows / n.rows;
  const T inv = T(1) / T(hw);
  const auto dy = t.grad_in(n);
  t.accumulate_with(n.inputs[0], [&](Map dx, bool assign) {
    for (Index b = 0; b < n.cols; ++b)
      for (Index c = 0; c < n.rows; ++c) {
        auto d = dx.col(b).segment(c * hw, hw).array();
        if (assign) d.setConstant(dy(c, b) * inv);
        else d += dy(c, b) * inv;
      }
  });
}

template <class T>
void add_relu_bw(Tape<T>& t, Node<T>& n) {
  using Map = typename Tape<T>::Map;
  const T* y = t.value(n.id).data();
  const T* g = t.grad_in(n).data();
  const Index size = n.rows * n.cols;
  for (int in : n.inputs)  // a plain loop: Eigen 3.4's select() does not vectorise
    t.accumulate_with(in, [&](Map d, bool assign) {
      T* dd = d.data();
      if (assign)
        for (Index q = 0; q < size; ++q) dd[q] = y[q] > T(0) ? g[q] : T(0);
      else
        for (Index q = 0; q < size; ++q) dd[q] += y[q] > T(0) ? g[q] : T(0);
    });
}

}  // namespace conv_detail

// 2-d convolution (cross-correlation, as PyTorch's Conv2d) of a batch of images x ((C_in*H*W) x B,
// channel-major, see the top) with weight ((C_out x C_in*K*K), column (c K + ky) K + kx: the
// layout of a linear layer's out x in) and bias (C_out x 1). Output: (C_out*H_out*W_out) x B in
// the same layout, shape conv2d_output_shape(in, spec); entry (co, oy, ox) of image b is
// bias[co] + sum over c, ky, kx of W(co, (c K + ky) K + kx) x[c, oy s + ky - p, ox s + kx - p]
// (zero outside the image). spec.out_channels must equal the weight's rows.
template <class T>
Var<T> conv2d(Var<T> x, Var<T> weight, Var<T> bias, ImageShape in, Conv2dSpec spec) {
  return conv_detail::conv2d(x, weight, &bias, in, spec);
}
// The same without a bias (a convolution followed by a normalisation needs none).
template <class T>
Var<T> conv2d(Var<T> x, Var<T> weight, ImageShape in, Conv2dSpec spec) {
  return conv_detail::conv2d<T>(x, weight, nullptr, in, spec);
}

// Group normalisation of each image on its own (it does not depend on the batch): the C channels
// are split into `groups` consecutive groups, each normalised over its channels x pixels to zero
// mean and unit variance (biased variance + eps, as PyTorch's GroupNorm), then scaled and shifted
// per channel by gamma and beta (C x 1). x and the output: (C*H*W) x B images of shape s.
template <class T>
Var<T> group_norm(Var<T> x, Var<T> gamma, Var<T> beta, ImageShape s, int groups, Scalar<T> eps = Scalar<T>(1e-5)) {
  return conv_detail::group_norm(x, gamma, beta, s, groups, eps, false, "group_norm");
}
// relu(group_norm(...)) in one node: one pass fewer forward and backward.
template <class T>
Var<T> group_norm_relu(Var<T> x, Var<T> gamma, Var<T> beta, ImageShape s, int groups, Scalar<T> eps = Scalar<T>(1e-5)) {
  return conv_detail::group_norm(x, gamma, beta, s, groups, eps, true, "group_norm_relu");
}

// relu(a + b) in one node (the end of a residual block): one pass fewer forward and backward.
template <class T>
Var<T> add_relu(Var<T> a, Var<T> b) {
  ops_detail::require_same_shape(a, b, "add_relu");
  Tape<T>& t = *a.tape;
  Node<T>& n = t.push(a.rows(), a.cols(), &conv_detail::add_relu_bw<T>, {a.id, b.id});
  t.out(n) = (t.value(a) + t.value(b)).cwiseMax(T(0));
  return {&t, n.id};
}

// Average pooling over kernel x kernel windows moved by stride, without padding: images of shape
// s ((C*H*W) x B) to avg_pool2d_output_shape(s, kernel, stride), same layout.
template <class T>
Var<T> avg_pool2d(Var<T> x, ImageShape s, int kernel, int stride) {
  Tape<T>& t = *x.tape;
  conv_detail::check_image(t, x, s, "avg_pool2d");
  if (kernel <= 0 || stride <= 0 || kernel > s.height || kernel > s.width || s.channels > conv_detail::kMaxField ||
      s.height > conv_detail::kMaxField || s.width > conv_detail::kMaxField)
    throw std::invalid_argument("avg_pool2d: kernel " + std::to_string(kernel) + ", stride " + std::to_string(stride) +
                                " do not fit images " + s.str() + " (positive, kernel at most the image)");
  const ImageShape out = avg_pool2d_output_shape(s, kernel, stride);
  Node<T>& n = t.push(out.size(), x.cols(), &conv_detail::avg_pool2d_bw<T>, {x.id});
  n.index[0] = conv_detail::pack4(s.channels, s.height, s.width, kernel);
  n.index[1] = stride;
  const T inv = T(1) / T(kernel * kernel);
  const auto xv = t.value(x);
  auto y = t.out(n);
  for (Eigen::Index b = 0; b < x.cols(); ++b)
    for (Eigen::Index c = 0; c < s.channels; ++c) {
      const T* img = xv.col(b).data() + c * s.pixels();
      T* o = y.col(b).data() + c * out.pixels();
      for (Eigen::Index oy = 0; oy < out.height; ++oy)
        for (Eigen::Index ox = 0; ox < out.width; ++ox) {
          T acc = 0;
          for (Eigen::Index ky = 0; ky < kernel; ++ky)
            for (Eigen::Index kx = 0; kx < kernel; ++kx) acc += img[(oy * stride + ky) * s.width + ox * stride + kx];
          o[oy * out.width + ox] = acc * inv;
        }
    }
  return {&t, n.id};
}

// Mean over the pixels of each channel: images of shape s ((C*H*W) x B) to C x B features.
template <class T>
Var<T> global_avg_pool(Var<T> x, ImageShape s) {
  Tape<T>& t = *x.tape;
  conv_detail::check_image(t, x, s, "global_avg_pool");
  Node<T>& n = t.push(s.channels, x.cols(), &conv_detail::global_avg_pool_bw<T>, {x.id});
  const Eigen::Index hw = s.pixels();
  const auto xv = t.value(x);
  auto y = t.out(n);
  for (Eigen::Index b = 0; b < x.cols(); ++b)
    for (Eigen::Index c = 0; c < s.channels; ++c) y(c, b) = xv.col(b).segment(c * hw, hw).mean();
  return {&t, n.id};
}

}  // namespace cider
