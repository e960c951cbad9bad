// Convolutional ops (autodiff/conv.hpp): values against naive loops, finite-difference Jacobians
// in double, batch independence, shape errors, and no heap allocation after warm-up (Eigen's own
// allocations trapped with EIGEN_RUNTIME_NO_MALLOC, everything else by counting operator new, as
// in test_no_alloc.cpp).
#include "alloc_counter.hpp"

#include <doctest/doctest.h>

#include "cider/autodiff/conv.hpp"
#include "cider/autodiff/grad_check.hpp"
#include "cider/nn/linear.hpp"

#include <random>

#include "expect_jacobian.hpp"
#include "test_util.hpp"

using namespace cider;
using M = Matrix<double>;
using Mf = Matrix<float>;
using V = Var<double>;
using Vars = std::vector<V>;
using test::expect_jacobian;
using test::random_matrix;
using test::expect_message;
using test::invalid_argument_message;
using Index = Eigen::Index;

namespace {

// For outputs too large for a full Jacobian: the gradient of sum(R .* output) against central
// differences along a few random directions of all inputs at once.
template <class Build>
void expect_directional(Build&& build, const std::vector<M>& inputs, unsigned seed, int directions = 4) {
  Tape<double> tape;
  std::vector<M> x = inputs;
  auto loss = [&](bool with_grad, Vars& vars) {
    tape.reset();
    vars.clear();
    for (const M& m : x) vars.push_back(with_grad ? tape.variable(m) : tape.constant(m));
    return build(tape, vars);
  };
  Vars vars;
  const V out0 = loss(false, vars);
  const M r = random_matrix(out0.rows(), out0.cols(), seed);
  auto value = [&] {
    Vars v;
    return loss(false, v).value().cwiseProduct(r).sum();
  };
  const V out = loss(true, vars);
  tape.backward(out, r);
  std::vector<M> grads;
  for (const V& v : vars) grads.push_back(tape.grad(v));
  for (int d = 0; d < directions; ++d) {
    std::vector<M> dir;
    double analytic = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      dir.push_back(random_matrix(x[i].rows(), x[i].cols(), seed * 31 + unsigned(d * 7 + i)));
      analytic += grads[i].cwiseProduct(dir[i]).sum();
    }
    const double h = 1e-5;
    for (std::size_t i = 0; i < x.size(); ++i) x[i] += h * dir[i];
    const double plus = value();
    for (std::size_t i = 0; i < x.size(); ++i) x[i] -= 2 * h * dir[i];
    const double minus = value();
    for (std::size_t i = 0; i < x.size(); ++i) x[i] += h * dir[i];
    const double numeric = (plus - minus) / (2 * h);
    INFO("direction " << d << ": analytic " << analytic << " vs numeric " << numeric);
    CHECK(std::abs(analytic - numeric) <= 1e-6 * std::max(1.0, std::abs(numeric)));
  }
}

// Naive convolution, straight from the definition (weight C_out x C_in*K*K, column (c K + ky) K + kx).
M naive_conv(const M& x, const M& w, const M* b, ImageShape in, Conv2dSpec s) {
  const ImageShape out = conv2d_output_shape(in, s);
  M y(out.size(), x.cols());
  for (Index n = 0; n < x.cols(); ++n)
    for (int co = 0; co < out.channels; ++co)
      for (int oy = 0; oy < out.height; ++oy)
        for (int ox = 0; ox < out.width; ++ox) {
          double acc = b ? (*b)(co, 0) : 0.0;
          for (int c = 0; c < in.channels; ++c)
            for (int ky = 0; ky < s.kernel; ++ky)
              for (int kx = 0; kx < s.kernel; ++kx) {
                const int iy = oy * s.stride + ky - s.padding, ix = ox * s.stride + kx - s.padding;
                if (iy < 0 || iy >= in.height || ix < 0 || ix >= in.width) continue;
                acc += w(co, (c * s.kernel + ky) * s.kernel + kx) * x(c * in.pixels() + iy * in.width + ix, n);
              }
          y(co * out.pixels() + oy * out.width + ox, n) = acc;
        }
  return y;
}

M naive_group_norm(const M& x, const M& gamma, const M& beta, ImageShape s, int groups, bool relu, double eps = 1e-5) {
  M y(x.rows(), x.cols());
  const Index len = s.size() / groups;
  for (Index n = 0; n < x.cols(); ++n)
    for (int g = 0; g < groups; ++g) {
      double mu = 0, var = 0;
      for (Index i = 0; i < len; ++i) mu += x(g * len + i, n);
      mu /= double(len);
      for (Index i = 0; i < len; ++i) var += (x(g * len + i, n) - mu) * (x(g * len + i, n) - mu);
      var /= double(len);
      for (Index i = 0; i < len; ++i) {
        const Index row = g * len + i, c = row / s.pixels();
        const double v = (x(row, n) - mu) / std::sqrt(var + eps) * gamma(c, 0) + beta(c, 0);
        y(row, n) = relu ? std::max(v, 0.0) : v;
      }
    }
  return y;
}

M naive_avg_pool(const M& x, ImageShape s, int k, int stride) {
  const ImageShape out = avg_pool2d_output_shape(s, k, stride);
  M y(out.size(), x.cols());
  for (Index n = 0; n < x.cols(); ++n)
    for (int c = 0; c < s.channels; ++c)
      for (int oy = 0; oy < out.height; ++oy)
        for (int ox = 0; ox < out.width; ++ox) {
          double acc = 0;
          for (int ky = 0; ky < k; ++ky)
            for (int kx = 0; kx < k; ++kx) acc += x(c * s.pixels() + (oy * stride + ky) * s.width + ox * stride + kx, n);
          y(c * out.pixels() + oy * out.width + ox, n) = acc / (k * k);
        }
  return y;
}

struct ConvCase {
  ImageShape in;
  Conv2dSpec spec;
  Index batch;
};
// Padding 0, 1 and 2, stride 1, 2 and 3, odd and even sizes, 1x1 kernels and kernels wider than
// the image, batch 1 and 3. Stride 1 with 2 padding = kernel - 1 takes conv2d's contiguous path;
// outputs of 256 pixels or more its one-image-per-GEMM path.
const std::vector<ConvCase> kConvCases = {
    {{2, 5, 4}, {3, 3, 1, 1}, 1}, {{3, 7, 5}, {2, 3, 2, 1}, 3}, {{1, 6, 6}, {2, 2, 2, 0}, 3}, {{2, 5, 5}, {3, 1, 1, 0}, 3},
    {{3, 4, 6}, {2, 3, 2, 0}, 1}, {{2, 5, 3}, {2, 5, 1, 2}, 3}, {{1, 7, 7}, {2, 3, 3, 1}, 3}, {{4, 3, 3}, {2, 3, 1, 1}, 1},
    {{3, 1, 1}, {2, 3, 1, 1}, 3}, {{1, 2, 7}, {2, 3, 1, 1}, 3}, {{2, 4, 4}, {2, 3, 1, 2}, 1}, {{2, 6, 4}, {3, 3, 2, 1}, 3},
    {{2, 1, 2}, {2, 5, 1, 2}, 3}, {{1, 3, 1}, {2, 5, 1, 2}, 1}, {{2, 2, 3}, {2, 4, 3, 2}, 3},
    // Stride 2 onto half the (even) size: the polyphase path for kernels 2 to 4, row by row for 1
    {{2, 8, 6}, {3, 4, 2, 1}, 3}, {{3, 4, 4}, {2, 1, 2, 0}, 3}, {{2, 2, 2}, {2, 3, 2, 1}, 1}, {{1, 6, 2}, {2, 5, 2, 2}, 3},
    // 256 output pixels or more: one image per GEMM, straight into the output
    {{1, 16, 16}, {2, 3, 1, 1}, 2}, {{2, 33, 32}, {2, 3, 2, 1}, 1}, {{1, 32, 32}, {2, 3, 2, 1}, 2},
};

std::string name(const ConvCase& c) {
  return "images " + c.in.str() + " x " + std::to_string(c.batch) + ", " + std::to_string(c.spec.out_channels) + " filters " +
         std::to_string(c.spec.kernel) + "x" + std::to_string(c.spec.kernel) + ", stride " + std::to_string(c.spec.stride) +
         ", padding " + std::to_string(c.spec.padding);
}

}  // namespace

TEST_CASE("conv2d: output shape") {
  const ImageShape o = conv2d_output_shape({3, 64, 64}, {16, 3, 2, 1});
  CHECK(o.channels == 16);
  CHECK(o.height == 32);
  CHECK(o.width == 32);
  const ImageShape odd = conv2d_output_shape({3, 7, 5}, {2, 3, 2, 1});
  CHECK(odd.height == 4);
  CHECK(odd.width == 3);
  const ImageShape p = avg_pool2d_output_shape({3, 7, 6}, 2, 2);
  CHECK(p.height == 3);
  CHECK(p.width == 3);
}

TEST_CASE("conv2d: values equal a naive loop, with and without bias, in double and float") {
  for (const ConvCase& c : kConvCases) {
    INFO(name(c));
    const Index patch = Index(c.in.channels) * c.spec.kernel * c.spec.kernel;
    const M x = random_matrix(c.in.size(), c.batch, 1), w = random_matrix(c.spec.out_channels, patch, 2),
            b = random_matrix(c.spec.out_channels, 1, 3);
    Tape<double> t;
    const M y = conv2d(t.view(x), t.view(w), t.view(b), c.in, c.spec).value();
    CHECK((y - naive_conv(x, w, &b, c.in, c.spec)).cwiseAbs().maxCoeff() < 1e-12);
    const M y0 = conv2d(t.view(x), t.view(w), c.in, c.spec).value();
    CHECK((y0 - naive_conv(x, w, nullptr, c.in, c.spec)).cwiseAbs().maxCoeff() < 1e-12);
    Tape<float> tf;
    const Mf xf = x.cast<float>(), wf = w.cast<float>(), bf = b.cast<float>();
    const Mf yf = conv2d(tf.view(xf), tf.view(wf), tf.view(bf), c.in, c.spec).value();
    CHECK((yf.cast<double>() - y).cwiseAbs().maxCoeff() < 1e-4);
  }
}

TEST_CASE("conv2d: a known image") {
  // One 3x3 image 1..9, a 2x2 kernel [[1, 0], [0, -1]] (x[y][x] - x[y+1][x+1]), stride 1, padding 0.
  M x(9, 1);
  for (int i = 0; i < 9; ++i) x(i, 0) = i + 1;
  M w(1, 4);
  w << 1, 0, 0, -1;
  Tape<double> t;
  const M y = conv2d(t.view(x), t.view(w), ImageShape{1, 3, 3}, Conv2dSpec{1, 2, 1, 0}).value();
  REQUIRE(y.rows() == 4);
  for (int i = 0; i < 4; ++i) CHECK(y(i, 0) == doctest::Approx(-4));
}

TEST_CASE("jacobian: conv2d with respect to input, weight and bias") {
  for (const ConvCase& c : kConvCases) {
    INFO(name(c));
    const Index patch = Index(c.in.channels) * c.spec.kernel * c.spec.kernel;
    const std::vector<M> in{random_matrix(c.in.size(), c.batch, 11), random_matrix(c.spec.out_channels, patch, 12),
                            random_matrix(c.spec.out_channels, 1, 13)};
    expect_jacobian([&](Tape<double>&, const Vars& v) { return conv2d(v[0], v[1], v[2], c.in, c.spec); }, in);
    expect_jacobian([&](Tape<double>&, const Vars& v) { return conv2d(v[0], v[1], c.in, c.spec); }, {in[0], in[1]});
  }
}

TEST_CASE("jacobian: conv2d when only some inputs take a gradient, and gradients that accumulate") {
  // The row-by-row, same-padding stride-1, polyphase stride-2 and one-image-per-GEMM paths.
  const std::vector<ConvCase> cases = {{{3, 7, 5}, {2, 3, 2, 1}, 3}, {{2, 5, 4}, {3, 3, 1, 1}, 3}, {{2, 6, 4}, {3, 3, 2, 1}, 3},
                                       {{1, 16, 16}, {2, 3, 1, 1}, 2}};
  for (const ConvCase& c : cases) {
    INFO(name(c));
    const Index patch = Index(c.in.channels) * c.spec.kernel * c.spec.kernel;
    const M x = random_matrix(c.in.size(), c.batch, 21), w = random_matrix(c.spec.out_channels, patch, 22),
            b = random_matrix(c.spec.out_channels, 1, 23);
    // Only the input (a frozen backbone under a trainable head), only the weight (the first layer
    // on camera images), only the bias.
    expect_jacobian([&](Tape<double>& t, const Vars& v) { return conv2d(v[0], t.constant(w), t.constant(b), c.in, c.spec); }, {x});
    expect_jacobian([&](Tape<double>& t, const Vars& v) { return conv2d(t.constant(x), v[0], t.constant(b), c.in, c.spec); }, {w});
    expect_jacobian([&](Tape<double>& t, const Vars& v) { return conv2d(t.constant(x), t.constant(w), v[0], c.in, c.spec); }, {b});
    // The same input and weight used twice: the second backward pass adds to the first's gradients.
    const M w2 = random_matrix(c.spec.out_channels, patch, 24);
    expect_jacobian([&](Tape<double>& t, const Vars& v) {
      const V y = conv2d(v[0], v[1], t.constant(b), c.in, c.spec);
      return y + conv2d(v[0], mul(v[1], t.constant(w2)), t.constant(b), c.in, c.spec);
    }, {x, w});
  }
}

TEST_CASE("conv2d: batches split into several chunks give the values and gradients of one image at a time") {
  // 16 channels of 24x24 with 3x3 kernels, stride 2, padding 1: 144 output pixels x 144 patch
  // entries = 162 KiB of im2col per image in double, so a batch of 5 runs as several chunks.
  const ImageShape in{16, 24, 24};
  const Conv2dSpec spec{8, 3, 2, 1};
  const Index batch = 5;
  REQUIRE(kConvChunkBytes / (Index(sizeof(double)) * 144 * 144) < batch);
  const M x = random_matrix(in.size(), batch, 31), w = random_matrix(8, 144, 32) * 0.1, b = random_matrix(8, 1, 33);
  Tape<double> t;
  const M y = conv2d(t.view(x), t.view(w), t.view(b), in, spec).value();
  CHECK((y - naive_conv(x, w, &b, in, spec)).cwiseAbs().maxCoeff() < 1e-12);
  expect_directional([&](Tape<double>&, const Vars& v) { return conv2d(v[0], v[1], v[2], in, spec); }, {x, w, b}, 34);
  // Many images per chunk: 3x3 images of 8 channels at stride 1 (9 x 72 entries per image); a
  // batch of two full chunks and a short one.
  const ImageShape small{8, 3, 3};
  const Conv2dSpec same{4, 3, 1, 1};
  const Index per_chunk = kConvChunkBytes / (Index(sizeof(double)) * 9 * 72);
  const M xs = random_matrix(small.size(), 2 * per_chunk + 7, 35), ws = random_matrix(4, 72, 36), bs = random_matrix(4, 1, 37);
  const M ys = conv2d(t.view(xs), t.view(ws), t.view(bs), small, same).value();
  CHECK((ys - naive_conv(xs, ws, &bs, small, same)).cwiseAbs().maxCoeff() < 1e-12);
  expect_directional([&](Tape<double>&, const Vars& v) { return conv2d(v[0], v[1], v[2], small, same); }, {xs, ws, bs}, 38);
}

TEST_CASE("group_norm: values equal a naive loop and do not depend on the batch") {
  const ImageShape s{6, 3, 5};
  for (int groups : {1, 2, 3, 6})
    for (bool relu : {false, true}) {
      INFO(groups << " groups, relu " << relu);
      const M x = random_matrix(s.size(), 3, 41) * 2 + M::Constant(s.size(), 3, 0.5), g = random_matrix(6, 1, 42),
              b = random_matrix(6, 1, 43);
      Tape<double> t;
      const V y = relu ? group_norm_relu(t.view(x), t.view(g), t.view(b), s, groups) : group_norm(t.view(x), t.view(g), t.view(b), s, groups);
      CHECK((y.value() - naive_group_norm(x, g, b, s, groups, relu)).cwiseAbs().maxCoeff() < 1e-12);
      // Image 1 alone gets the values it gets in the batch (up to rounding: Eigen's vectorised sums
      // start at other alignments).
      const M x1 = x.col(1);
      const V y1 = relu ? group_norm_relu(t.view(x1), t.view(g), t.view(b), s, groups) : group_norm(t.view(x1), t.view(g), t.view(b), s, groups);
      CHECK((y1.value() - y.value().col(1)).cwiseAbs().maxCoeff() < 1e-14);
    }
}

TEST_CASE("jacobian: group_norm and group_norm_relu") {
  struct Case {
    ImageShape s;
    int groups;
    Index batch;
  };
  for (const Case& c : {Case{{4, 3, 2}, 2, 3}, Case{{3, 1, 1}, 1, 1}, Case{{6, 5, 3}, 3, 3}, Case{{4, 2, 3}, 4, 1}}) {
    INFO("images " << c.s.str() << ", " << c.groups << " groups, batch " << c.batch);
    const std::vector<M> in{random_matrix(c.s.size(), c.batch, 51), random_matrix(c.s.channels, 1, 52, 0.5, 1.5),
                            random_matrix(c.s.channels, 1, 53)};
    expect_jacobian([&](Tape<double>&, const Vars& v) { return group_norm(v[0], v[1], v[2], c.s, c.groups); }, in);
    expect_jacobian([&](Tape<double>&, const Vars& v) { return group_norm_relu(v[0], v[1], v[2], c.s, c.groups); }, in);
    // Only the input; only scale and bias.
    expect_jacobian([&](Tape<double>& t, const Vars& v) { return group_norm(v[0], t.constant(in[1]), t.constant(in[2]), c.s, c.groups); },
                    {in[0]});
    expect_jacobian([&](Tape<double>& t, const Vars& v) { return group_norm_relu(t.constant(in[0]), v[0], v[1], c.s, c.groups); },
                    {in[1], in[2]});
  }
}

TEST_CASE("add_relu: relu(a + b) in value and Jacobian") {
  const M a = random_matrix(7, 3, 91), b = random_matrix(7, 3, 92);
  Tape<double> t;
  CHECK(add_relu(t.view(a), t.view(b)).value() == (a + b).cwiseMax(0.0));
  expect_jacobian([](Tape<double>&, const Vars& v) { return add_relu(v[0], v[1]); }, {a, b});
  expect_jacobian([](Tape<double>&, const Vars& v) { return add_relu(v[0], v[0]); }, {a});  // one input twice
  expect_jacobian([&](Tape<double>& tt, const Vars& v) { return add_relu(tt.constant(a), v[0]); }, {b});
  const M c = random_matrix(7, 2, 93);
  CHECK(invalid_argument_message([&] { add_relu(t.view(a), t.view(c)); }).find("add_relu: shapes 7x3 and 7x2 differ") != std::string::npos);
}

TEST_CASE("pooling: values equal a naive loop") {
  const ImageShape s{3, 7, 6};
  const M x = random_matrix(s.size(), 3, 61);
  Tape<double> t;
  for (auto [k, stride] : {std::pair{2, 2}, std::pair{3, 2}, std::pair{3, 1}, std::pair{1, 1}, std::pair{6, 1}}) {
    INFO("kernel " << k << ", stride " << stride);
    CHECK((avg_pool2d(t.view(x), s, k, stride).value() - naive_avg_pool(x, s, k, stride)).cwiseAbs().maxCoeff() < 1e-12);
  }
  M mean(3, 3);
  for (Index n = 0; n < 3; ++n)
    for (int c = 0; c < 3; ++c) mean(c, n) = x.col(n).segment(c * 42, 42).mean();
  CHECK((global_avg_pool(t.view(x), s).value() - mean).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("jacobian: avg_pool2d and global_avg_pool") {
  for (Index batch : {1, 3}) {
    const ImageShape s{2, 5, 4};
    const M x = random_matrix(s.size(), batch, 71);
    expect_jacobian([&](Tape<double>&, const Vars& v) { return avg_pool2d(v[0], s, 2, 2); }, {x});
    expect_jacobian([&](Tape<double>&, const Vars& v) { return avg_pool2d(v[0], s, 3, 1); }, {x});
    expect_jacobian([&](Tape<double>&, const Vars& v) { return global_avg_pool(v[0], s); }, {x});
  }
}

TEST_CASE("jacobian: a residual stage (conv, group norm, relu, residual add, pooling)") {
  // x (2x7x5) -> stride-2 conv (3 ch, 4x3) -> group_norm_relu = h -> conv (same) -> group_norm = r
  // -> relu(h + r) -> global_avg_pool; with respect to the image and every parameter.
  const ImageShape in{2, 7, 5};
  const Conv2dSpec down{4, 3, 2, 1}, same{4, 3, 1, 1};
  const ImageShape mid = conv2d_output_shape(in, down);
  for (Index batch : {1, 3}) {
    const std::vector<M> p{random_matrix(in.size(), batch, 81),       random_matrix(4, 18, 82), random_matrix(4, 1, 83),
                           random_matrix(4, 1, 84, 0.5, 1.5),         random_matrix(4, 1, 85),  random_matrix(4, 36, 86),
                           random_matrix(4, 1, 87, 0.5, 1.5),         random_matrix(4, 1, 88)};
    expect_jacobian(
        [&](Tape<double>&, const Vars& v) {
          const V h = group_norm_relu(conv2d(v[0], v[1], v[2], in, down), v[3], v[4], mid, 2);
          const V r = group_norm(conv2d(h, v[5], mid, same), v[6], v[7], mid, 2);
          return global_avg_pool(relu(h + r), mid);
        },
        p);
    expect_jacobian(  // the same with the fused add_relu and an average pool
        [&](Tape<double>&, const Vars& v) {
          const V h = group_norm_relu(conv2d(v[0], v[1], v[2], in, down), v[3], v[4], mid, 2);
          const V r = group_norm(conv2d(h, v[5], mid, same), v[6], v[7], mid, 2);
          return avg_pool2d(add_relu(h, r), mid, 2, 1);
        },
        p);
  }
}

TEST_CASE("bad shapes throw std::invalid_argument naming the op and the shapes") {
  Tape<double> t;
  const ImageShape s{3, 4, 5};
  const M x = random_matrix(60, 2, 1), w = random_matrix(4, 27, 2), b = random_matrix(4, 1, 3);
  const V xv = t.view(x), wv = t.view(w), bv = t.view(b);
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, bv, ImageShape{3, 4, 4}, Conv2dSpec{4, 3, 1, 1}); }),
         {"conv2d", "60x2", "3x4x4"});
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, bv, s, Conv2dSpec{4, 5, 1, 1}); }), {"conv2d", "4x27", "4x75"});
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, bv, s, Conv2dSpec{5, 3, 1, 1}); }), {"conv2d", "4x27", "5x27"});
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, t.view(M(random_matrix(3, 1, 4))), s, Conv2dSpec{4, 3, 1, 1}); }),
         {"conv2d", "bias is 3x1", "4x1"});
  expect_message(invalid_argument_message([&] { conv2d(xv, t.view(M(random_matrix(4, 147, 5))), s, Conv2dSpec{4, 7, 1, 0}); }),
         {"conv2d", "3x4x5", "kernel 7", "larger than the padded image"});
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, s, Conv2dSpec{4, 3, 0, 1}); }), {"conv2d", "stride 0"});
  expect_message(invalid_argument_message([&] { conv2d(xv, wv, s, Conv2dSpec{4, 3, 1, -1}); }), {"conv2d", "padding -1"});
  const M g = M::Ones(3, 1);
  expect_message(invalid_argument_message([&] { group_norm(xv, t.view(g), t.view(g), s, 2); }), {"group_norm", "2 groups", "3x4x5"});
  expect_message(invalid_argument_message([&] { group_norm_relu(xv, t.view(b), t.view(b), s, 1); }), {"group_norm_relu", "3x1", "4x1"});
  expect_message(invalid_argument_message([&] { group_norm(xv, t.view(g), t.view(g), ImageShape{3, 5, 5}, 1); }),
         {"group_norm", "60x2", "3x5x5"});
  expect_message(invalid_argument_message([&] { avg_pool2d(xv, s, 5, 1); }), {"avg_pool2d", "kernel 5", "3x4x5"});
  expect_message(invalid_argument_message([&] { avg_pool2d(xv, ImageShape{2, 4, 5}, 2, 2); }), {"avg_pool2d", "60x2", "2x4x5"});
  expect_message(invalid_argument_message([&] { global_avg_pool(xv, ImageShape{0, 4, 5}); }), {"global_avg_pool", "0x4x5"});
}

namespace {
// A small residual backbone in float, 3 x 32 x 32 images (the first stage's 16 x 16 outputs take
// conv2d's one-image-per-GEMM path, the second stage's the chunked one): two stages of [stride-2 conv ->
// group_norm_relu = h; conv -> group_norm = r; add_relu(h, r)], then a global average pool and a
// linear head; loss = mean of the head.
struct TinyBackbone {
  ParamStore<float> store;
  std::vector<ParamRef> conv_w, gn_g, gn_b;
  ParamRef head_w, head_b;
  std::mt19937_64 rng{3};
  TinyBackbone() {
    int c_in = 3;
    for (int stage = 0; stage < 2; ++stage) {
      const int c = 8 << stage;
      for (int j = 0; j < 2; ++j) {
        const int in = j == 0 ? c_in : c;
        conv_w.push_back(store.add("encoder", "w" + std::to_string(stage) + std::to_string(j), c, in * 9));
        init_uniform(store, conv_w.back(), 1.f / std::sqrt(float(in * 9)), rng);
        gn_g.push_back(store.add("encoder", "g" + std::to_string(stage) + std::to_string(j), c, 1));
        store.value(gn_g.back()).setOnes();
        gn_b.push_back(store.add("encoder", "b" + std::to_string(stage) + std::to_string(j), c, 1));
      }
      c_in = c;
    }
    head_w = store.add("head", "w", 4, 16);
    init_uniform(store, head_w, 0.25f, rng);
    head_b = store.add("head", "b", 4, 1);
  }
  Var<float> forward(Tape<float>& t, Var<float> x) {
    ImageShape s{3, 32, 32};
    for (int stage = 0; stage < 2; ++stage) {
      const int c = 8 << stage;
      const Conv2dSpec down{c, 3, 2, 1}, same{c, 3, 1, 1};
      const ImageShape o = conv2d_output_shape(s, down);
      const Var<float> h = group_norm_relu(conv2d(x, t.param(store, conv_w[2 * stage]), s, down), t.param(store, gn_g[2 * stage]),
                                           t.param(store, gn_b[2 * stage]), o, 4);
      const Var<float> r = group_norm(conv2d(h, t.param(store, conv_w[2 * stage + 1]), o, same), t.param(store, gn_g[2 * stage + 1]),
                                      t.param(store, gn_b[2 * stage + 1]), o, 4);
      x = add_relu(h, r);
      s = o;
    }
    return linear(t.param(store, head_w), global_avg_pool(x, s), t.param(store, head_b));
  }
};
}  // namespace

TEST_CASE("a backbone's forward + backward, and batch-1 forward, allocate nothing after warm-up") {
  TinyBackbone net;
  const Mf images = Mf::Random(3 * 1024, 6), image = images.col(0);
  Tape<float> train, act;
  float loss = 0, out = 0;
  auto update = [&] {
    train.reset(GroupMask::all());
    const Var<float> l = mean(net.forward(train, train.view(images.data(), 3072, 6)));
    train.backward(l);
    loss = l.value()(0, 0);
  };
  auto forward1 = [&] {
    act.reset();
    out = net.forward(act, act.view(image.data(), 3072, 1)).value().sum();
  };
  update();
  update();
  forward1();
  forward1();
  CHECK(allocations_during([&] {
          for (int i = 0; i < 3; ++i) {
            update();
            forward1();
          }
        }) == 0);
  CHECK(std::isfinite(loss));
  CHECK(std::isfinite(out));
  CHECK(net.store.grads(0).cwiseAbs().maxCoeff() > 0);  // the backward pass really ran
  // Batch 1 gives image 0 the value it gets in the batch (up to rounding: GEMM blocking differs).
  act.reset();
  const Mf one = net.forward(act, act.view(image.data(), 3072, 1)).value();
  train.reset();
  const Mf all = net.forward(train, train.view(images.data(), 3072, 6)).value();
  CHECK((one.col(0) - all.col(0)).cwiseAbs().maxCoeff() < 1e-5f);
}
