#include <doctest/doctest.h>

#include "cider/autodiff/fused.hpp"
#include "cider/autodiff/grad_check.hpp"

#include <random>
#include <tuple>

#include "expect_jacobian.hpp"
#include "test_util.hpp"

using namespace cider;
using M = Matrix<double>;
using V = Var<double>;
using Vars = std::vector<V>;

using test::expect_jacobian;
using test::random_matrix;

TEST_CASE("jacobian: add, sub, mul, scale, add_scalar, negate") {
  const std::vector<M> in{random_matrix(3, 4, 1), random_matrix(3, 4, 2)};
  expect_jacobian([](Tape<double>&, const Vars& v) { return v[0] + v[1]; }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return v[0] - v[1]; }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return mul(v[0], v[1]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return 2.5 * v[0]; }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return add_scalar(-v[0], 0.3); }, in);
}

TEST_CASE("jacobian: matmul and linear") {
  expect_jacobian([](Tape<double>&, const Vars& v) { return matmul(v[0], v[1]); },
                  {random_matrix(3, 5, 3), random_matrix(5, 2, 4)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return linear(v[0], v[1], v[2]); },
                  {random_matrix(3, 5, 5), random_matrix(5, 4, 6), random_matrix(3, 1, 7)});
  // The bias gradient alone (row sums of the incoming gradient), and a batch of one.
  const M w = random_matrix(3, 5, 5), x = random_matrix(5, 4, 6);
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return linear(t.constant(w), t.constant(x), v[0]); }, {random_matrix(3, 1, 7)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return linear(v[0], v[1], v[2]); },
                  {random_matrix(3, 5, 5), random_matrix(5, 1, 6), random_matrix(3, 1, 7)});
}

TEST_CASE("jacobian: linear_concat, with every input or only some taking a gradient") {
  // W (3 x (4 + 2)), x1 (4 x 5), x2 (2 x 5), b (3 x 1).
  const M w = random_matrix(3, 6, 50), x1 = random_matrix(4, 5, 51), x2 = random_matrix(2, 5, 52), b = random_matrix(3, 1, 53);
  expect_jacobian([](Tape<double>&, const Vars& v) { return linear_concat(v[0], v[1], v[2], v[3]); }, {w, x1, x2, b});
  // Only x2 takes a gradient (the critic's first layer in the actor update): W, x1, b constants.
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return linear_concat(t.constant(w), t.constant(x1), v[0], t.constant(b)); },
                  {x2});
  // Only x1; and only the parameters (the critic update without an encoder).
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return linear_concat(t.constant(w), v[0], t.constant(x2), t.constant(b)); },
                  {x1});
  expect_jacobian([&](Tape<double>& t, const Vars& v) { return linear_concat(v[0], t.constant(x1), t.constant(x2), v[1]); }, {w, b});

  // Same value and gradients as linear on the concatenation, and no gradient for a constant part.
  Tape<double> t;
  const V wv = t.variable(w), x1v = t.constant(x1), x2v = t.variable(x2), bv = t.variable(b);
  const V y = linear_concat(wv, x1v, x2v, bv);
  M x12(6, 5);
  x12 << x1, x2;
  const M expected = (w * x12).colwise() + b.col(0);
  CHECK((y.value() - expected).cwiseAbs().maxCoeff() < 1e-12);
  const M seed = random_matrix(3, 5, 54);
  t.backward(y, seed);
  CHECK((t.grad(wv) - seed * x12.transpose()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((t.grad(x2v) - w.rightCols(2).transpose() * seed).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((t.grad(bv) - seed.rowwise().sum()).cwiseAbs().maxCoeff() < 1e-12);
  CHECK_FALSE(t.node(x1v.id).has_grad);

  // Blocked GEMM sizes (the float path of a 256-wide critic layer, scaled down) agree with linear.
  Tape<float> tf;
  const Matrix<float> wf = random_matrix(40, 70, 55).cast<float>(), af = random_matrix(64, 33, 56).cast<float>(),
                      cf = random_matrix(6, 33, 57).cast<float>(), bf = random_matrix(40, 1, 58).cast<float>();
  Matrix<float> acf(70, 33);
  acf << af, cf;
  const auto yf = linear_concat(tf.constant(wf), tf.constant(af), tf.constant(cf), tf.constant(bf)).value();
  const auto yl = linear(tf.constant(wf), tf.constant(acf), tf.constant(bf)).value();
  CHECK((yf - yl).cwiseAbs().maxCoeff() < 1e-4f);
}

TEST_CASE("jacobian: broadcast of scalar, column and row") {
  expect_jacobian([](Tape<double>&, const Vars& v) { return broadcast(v[0], 3, 4); }, {random_matrix(1, 1, 8)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return broadcast(v[0], 3, 4); }, {random_matrix(3, 1, 9)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return broadcast(v[0], 3, 4); }, {random_matrix(1, 4, 10)});
}

TEST_CASE("jacobian: elementwise nonlinearities") {
  const std::vector<M> in{random_matrix(3, 4, 11, -2, 2)};
  expect_jacobian([](Tape<double>&, const Vars& v) { return tanh(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return exp(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return softplus(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return square(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return log(v[0]); }, {random_matrix(3, 4, 12, 0.2, 3)});
  // relu and clamp away from their kinks, where the derivative is defined.
  M kinked = random_matrix(3, 4, 13, 0.1, 1);
  kinked(0, 0) = -0.5;
  kinked(2, 1) = -0.7;
  kinked(1, 3) = 1.8;
  expect_jacobian([](Tape<double>&, const Vars& v) { return relu(v[0]); }, {kinked});
  expect_jacobian([](Tape<double>&, const Vars& v) { return clamp(v[0], -0.6, 1.5); }, {kinked});
}

TEST_CASE("softplus is stable for large magnitudes") {
  Tape<double> t;
  M x(1, 3);
  x << -800, 0, 800;
  const M y = softplus(t.constant(x)).value();
  CHECK(y(0) == doctest::Approx(0.0));
  CHECK(y(1) == doctest::Approx(std::log(2.0)));
  CHECK(y(2) == doctest::Approx(800.0));
}

TEST_CASE("jacobian: elementwise min sends the gradient to the smaller input") {
  expect_jacobian([](Tape<double>&, const Vars& v) { return min(v[0], v[1]); },
                  {random_matrix(3, 4, 14), random_matrix(3, 4, 15)});
  Tape<double> t;
  V a = t.variable(M::Constant(1, 2, 1.0));
  M bm(1, 2);
  bm << 0.0, 2.0;
  V b = t.variable(bm);
  t.backward(sum(min(a, b)));
  CHECK(t.grad(a)(0, 0) == 0.0);
  CHECK(t.grad(a)(0, 1) == 1.0);
  CHECK(t.grad(b)(0, 0) == 1.0);
  CHECK(t.grad(b)(0, 1) == 0.0);
}

TEST_CASE("jacobian: reductions") {
  const std::vector<M> in{random_matrix(3, 4, 16)};
  expect_jacobian([](Tape<double>&, const Vars& v) { return sum(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return mean(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return colwise_sum(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return colwise_mean(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return rowwise_sum(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return rowwise_mean(v[0]); }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return colwise_min(v[0]); }, in);
  Tape<double> t;
  const M x = in[0];
  CHECK(colwise_sum(t.constant(x)).value().isApprox(x.colwise().sum()));
  CHECK(rowwise_mean(t.constant(x)).value().isApprox(x.rowwise().mean()));
  CHECK(colwise_min(t.constant(x)).value().isApprox(x.colwise().minCoeff()));
}

TEST_CASE("jacobian: concat and slice of rows") {
  expect_jacobian([](Tape<double>&, const Vars& v) { return concat_rows(Vars{v[0], v[1], v[0]}); },
                  {random_matrix(2, 3, 17), random_matrix(4, 3, 18)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return slice_rows(v[0], 1, 2); }, {random_matrix(5, 3, 19)});
}

TEST_CASE("stop_gradient passes the value and blocks the gradient") {
  Tape<double> t;
  V x = t.variable(random_matrix(2, 2, 20));
  V y = mul(x, stop_gradient(x));  // d/dx = stop(x), not 2x
  t.backward(sum(y));
  CHECK(t.grad(x).isApprox(x.value()));
}

TEST_CASE("a node used twice accumulates its gradient") {
  Tape<double> t;
  V x = t.variable(random_matrix(2, 3, 21));
  V y = x + x;
  t.backward(sum(mul(y, x)));  // sum(2 x^2) -> 4x
  CHECK(t.grad(x).isApprox(4 * x.value()));
}

TEST_CASE("jacobian: layer_norm and layer_norm_tanh") {
  expect_jacobian([](Tape<double>&, const Vars& v) { return layer_norm(v[0], v[1], v[2]); },
                  {random_matrix(5, 3, 22, -2, 2), random_matrix(5, 1, 23), random_matrix(5, 1, 24)});
  expect_jacobian([](Tape<double>&, const Vars& v) { return layer_norm_tanh(v[0], v[1], v[2]); },
                  {random_matrix(5, 3, 22, -2, 2), random_matrix(5, 1, 23), random_matrix(5, 1, 24)});
  // Only the input, or only scale and bias, taking a gradient (a frozen or an input-less layer).
  {
    const M x = random_matrix(5, 3, 22, -2, 2), gm = random_matrix(5, 1, 23), bt = random_matrix(5, 1, 24);
    for (const bool with_tanh : {false, true}) {
      auto ln = [with_tanh](V a, V b, V c) { return with_tanh ? layer_norm_tanh(a, b, c) : layer_norm(a, b, c); };
      expect_jacobian([&](Tape<double>& t, const Vars& v) { return ln(v[0], t.constant(gm), t.constant(bt)); }, {x});
      expect_jacobian([&](Tape<double>& t, const Vars& v) { return ln(t.constant(x), v[0], v[1]); }, {gm, bt});
      expect_jacobian([&](Tape<double>& t, const Vars& v) { return ln(t.constant(x), t.constant(gm), v[0]); }, {bt});
    }
  }
  {
    Tape<double> t;
    const M x = random_matrix(4, 3, 26), gm = random_matrix(4, 1, 27), bt = random_matrix(4, 1, 28);
    CHECK(layer_norm_tanh(t.constant(x), t.constant(gm), t.constant(bt)).value().isApprox(
        M(layer_norm(t.constant(x), t.constant(gm), t.constant(bt)).value().array().tanh())));
  }
  Tape<double> t;
  const M x = random_matrix(6, 4, 25, -3, 3);
  const M y = layer_norm(t.constant(x), t.constant(M::Ones(6, 1)), t.constant(M::Zero(6, 1)), 0.0).value();
  CHECK(y.colwise().mean().cwiseAbs().maxCoeff() < 1e-12);
  CHECK((y.array().square().colwise().mean() - 1).abs().maxCoeff() < 1e-9);
}

TEST_CASE("jacobian: squashed Gaussian sample and log-prob") {
  const std::vector<M> in{random_matrix(3, 4, 26), random_matrix(3, 4, 27, -1.5, 0.5), random_matrix(3, 4, 28, -2, 2)};
  expect_jacobian([](Tape<double>&, const Vars& v) { return squashed_gaussian_sample(v[0], v[1], v[2]).action; }, in);
  expect_jacobian([](Tape<double>&, const Vars& v) { return squashed_gaussian_sample(v[0], v[1], v[2]).log_prob; }, in);
}

TEST_CASE("squashed log-prob equals the change-of-variables density") {
  Tape<double> t;
  const M mu = random_matrix(2, 3, 29), ls = random_matrix(2, 3, 30, -1, 0), eps = random_matrix(2, 3, 31, -3, 3);
  auto s = squashed_gaussian_sample(t.constant(mu), t.constant(ls), t.constant(eps));
  const M u = mu.array() + ls.array().exp() * eps.array();
  const M direct = (-0.5 * eps.array().square() - ls.array() - 0.5 * std::log(2 * M_PI) -
                    (1 - u.array().tanh().square()).log())
                       .colwise()
                       .sum();
  CHECK(s.log_prob.value().isApprox(direct, 1e-10));
  CHECK(s.action.value().isApprox(M(u.array().tanh())));
  // Far in the tail the naive log(1 - tanh^2) is -inf; the stable form stays finite.
  const M big = M::Constant(1, 1, 30.0);
  auto tail = squashed_gaussian_sample(t.constant(big), t.constant(M::Zero(1, 1)), t.constant(M::Zero(1, 1)));
  CHECK(std::isfinite(tail.log_prob.value()(0, 0)));
  CHECK(tail.log_prob.value()(0, 0) == doctest::Approx(-0.5 * std::log(2 * M_PI) - 2 * (std::log(2.0) - 30.0)));
}

TEST_CASE("jacobian: Gaussian log-prob and KL") {
  const std::vector<M> in{random_matrix(3, 4, 32), random_matrix(3, 4, 33, -1, 0.5), random_matrix(3, 4, 34),
                          random_matrix(3, 4, 35, -1, 0.5)};
  expect_jacobian([](Tape<double>&, const Vars& v) { return gaussian_log_prob(v[0], v[1], v[2]); },
                  {in[0], in[1], in[2]});
  expect_jacobian([](Tape<double>&, const Vars& v) { return gaussian_kl(v[0], v[1], v[2], v[3]); }, in);
}

TEST_CASE("Gaussian KL matches its closed form and vanishes on equal arguments") {
  Tape<double> t;
  M mp(1, 1), lp(1, 1), mq(1, 1), lq(1, 1);
  mp << 0.3;
  lp << std::log(0.5);
  mq << -0.2;
  lq << std::log(1.5);
  const double kl = gaussian_kl(t.constant(mp), t.constant(lp), t.constant(mq), t.constant(lq)).value()(0, 0);
  const double expected = std::log(1.5 / 0.5) + (0.25 + 0.25) / (2 * 2.25) - 0.5;
  CHECK(kl == doctest::Approx(expected).epsilon(1e-12));
  CHECK(gaussian_kl(t.constant(mp), t.constant(lp), t.constant(mp), t.constant(lp)).value()(0, 0) ==
        doctest::Approx(0.0));
}

TEST_CASE("jacobian: spatial embedding") {
  // F = 2 masks over H*W = 6 pixels, C = 3 channels, batch 2.
  expect_jacobian([](Tape<double>&, const Vars& v) { return spatial_embedding(v[0], v[1]); },
                  {random_matrix(2, 6, 36), random_matrix(18, 2, 37)});
  Tape<double> t;
  const M masks = random_matrix(2, 6, 38), x = random_matrix(18, 1, 39);
  const M y = spatial_embedding(t.constant(masks), t.constant(x)).value();
  for (int c = 0; c < 3; ++c)
    for (int f = 0; f < 2; ++f) CHECK(y(f + 2 * c, 0) == doctest::Approx(masks.row(f).dot(x.block(6 * c, 0, 6, 1).col(0))));
}

TEST_CASE("shape mismatches name the op and both shapes") {
  Tape<float> t;
  auto a = t.constant(Matrix<float>::Zero(3, 4));
  auto b = t.constant(Matrix<float>::Zero(3, 5));
  CHECK_THROWS_WITH_AS(a + b, "add: shapes 3x4 and 3x5 differ", std::invalid_argument);
  CHECK_THROWS_AS(matmul(a, b), std::invalid_argument);
  CHECK_THROWS_AS(slice_rows(a, 2, 2), std::invalid_argument);
  auto w = t.constant(Matrix<float>::Zero(2, 7));
  auto bias = t.constant(Matrix<float>::Zero(2, 1));
  CHECK_THROWS_WITH_AS(linear_concat(w, a, a, bias),
                       "linear_concat: weight 2x7, inputs 3x4 and 3x4, bias 2x1 do not fit (expected weight out x (in1 + in2), "
                       "inputs in1 x batch and in2 x batch, bias out x 1)",
                       std::invalid_argument);
  CHECK_THROWS_AS(linear_concat(w, a, b, bias), std::invalid_argument);
  CHECK_THROWS_AS(t.backward(a), std::invalid_argument);
}

TEST_CASE("check_gradient reports a wrong gradient") {
  // A deliberately wrong custom op: value x^2, gradient claimed to be x.
  auto wrong = [](Tape<double>& t, const Vars& v) {
    Node<double>& n = t.push(v[0].rows(), v[0].cols(),
                             [](Tape<double>& tp, Node<double>& nd) {
                               tp.accumulate(nd.inputs[0], tp.grad_in(nd).cwiseProduct(tp.value(nd.inputs[0])));
                             },
                             {v[0].id});
    t.out(n) = t.value(v[0]).cwiseAbs2();
    return sum(V{&t, n.id});
  };
  const GradCheckResult r = check_gradient(wrong, {random_matrix(2, 2, 40, 0.5, 1)});
  CHECK_FALSE(r.ok);
  CHECK(r.worst.find("input 0") != std::string::npos);
}

TEST_CASE("Gemm matches Eigen's product for every transpose combination and for blocked sizes") {
  Gemm<double> gemm;
  for (const auto& [m, n, k] : {std::tuple<int, int, int>{300, 257, 520}, {64, 256, 256}, {1, 40, 30}, {7, 1, 9}, {5, 6, 1}, {3, 4, 2}}) {
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb) {
        const M a = ta ? random_matrix(k, m, 41) : random_matrix(m, k, 41);
        const M b = tb ? random_matrix(n, k, 42) : random_matrix(k, n, 42);
        const M expected = (ta ? M(a.transpose()) : a) * (tb ? M(b.transpose()) : b);
        M c = random_matrix(m, n, 43);
        const M c0 = c;
        gemm.run(Eigen::Map<M>(c.data(), m, n), Eigen::Map<const M>(a.data(), a.rows(), a.cols()), ta,
                 Eigen::Map<const M>(b.data(), b.rows(), b.cols()), tb, false);
        INFO("m=" << m << " n=" << n << " k=" << k << " ta=" << ta << " tb=" << tb);
        CHECK((c - expected).cwiseAbs().maxCoeff() < 1e-10 * k);
        c = c0;
        gemm.run(Eigen::Map<M>(c.data(), m, n), Eigen::Map<const M>(a.data(), a.rows(), a.cols()), ta,
                 Eigen::Map<const M>(b.data(), b.rows(), b.cols()), tb, true);
        CHECK((c - expected - c0).cwiseAbs().maxCoeff() < 1e-10 * k);
      }
  }
}

TEST_CASE("scalar arguments convert to the tape's scalar type") {
  Tape<float> t;
  const auto x = t.constant(Matrix<float>::Constant(2, 2, 2.0f));
  CHECK((0.5 * x).value()(0, 0) == 1.0f);
  CHECK((x * 3).value()(1, 1) == 6.0f);
  CHECK(clamp(x, 0, 1.5).value()(0, 1) == 1.5f);
  CHECK(add_scalar(x, 1.0).value()(1, 0) == 3.0f);
}
