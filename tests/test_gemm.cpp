// Gemm<float> against a naive double-precision product over many shapes (tile multiples and
// not), all transpose combinations, overwrite and accumulate, with every kernel this CPU runs
// (Eigen's, and cider's AVX2 and AVX-512 kernels where the CPU has them). cider's two kernels must
// give the same bits on every shape covered (gemm.hpp says why), and Gemm must pick the widest of
// them the CPU has, not fall back to Eigen's.
#include <doctest/doctest.h>

#include "cider/autodiff/gemm.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <optional>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

using cider::Gemm;
using cider::GemmKernel;

namespace {

using Mf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic>;
using Md = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic>;
using Map = Gemm<float>::Map;
using ConstMap = Gemm<float>::ConstMap;
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
constexpr float kGuard = 12345.f;

// A rows x cols matrix stored at an odd offset inside a larger buffer whose other entries are
// `pad`: reading outside the matrix (NaN) or writing outside it (guard) shows in the result.
struct Stored {
  Eigen::Index rows, cols;
  std::vector<float> buffer;
  static constexpr Eigen::Index kOffset = 3;
  Stored(Eigen::Index r, Eigen::Index c, float pad) : rows(r), cols(c), buffer(r * c + 2 * kOffset + 40, pad) {}
  float* data() { return buffer.data() + kOffset; }
  const float* data() const { return buffer.data() + kOffset; }
  float& operator()(Eigen::Index i, Eigen::Index j) { return data()[i + j * rows]; }
  float operator()(Eigen::Index i, Eigen::Index j) const { return data()[i + j * rows]; }
  bool pad_intact(float pad) const {
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(buffer.size()); ++i)
      if ((i < kOffset || i >= kOffset + rows * cols) && !(buffer[i] == pad || (std::isnan(pad) && std::isnan(buffer[i]))))
        return false;
    return true;
  }
};

Stored random_stored(Eigen::Index rows, Eigen::Index cols, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Stored s(rows, cols, kNan);
  for (Eigen::Index i = 0; i < rows * cols; ++i) s.data()[i] = u(rng);
  return s;
}

// Runs C = op(A) op(B) and C += op(A) op(B) and compares both with the double-precision product,
// entry by entry within (k + 2) float epsilons of sum_p |op(A)_ip op(B)_pj| + |C0_ij|. Returns
// both results (overwrite, then accumulate) and checks that the kernel asked for computed them.
std::vector<float> check_product(Gemm<float>& gemm, GemmKernel kernel, Eigen::Index m, Eigen::Index n, Eigen::Index k, bool ta, bool tb,
                   unsigned seed) {
  std::mt19937 rng(seed);
  const Stored a = ta ? random_stored(k, m, rng) : random_stored(m, k, rng);
  const Stored b = tb ? random_stored(n, k, rng) : random_stored(k, n, rng);
  const Stored c0 = random_stored(m, n, rng);
  auto op_a = [&](Eigen::Index i, Eigen::Index p) { return double(ta ? a(p, i) : a(i, p)); };
  auto op_b = [&](Eigen::Index p, Eigen::Index j) { return double(tb ? b(j, p) : b(p, j)); };
  Md ref(m, n), abs_ref(m, n);
  for (Eigen::Index j = 0; j < n; ++j)
    for (Eigen::Index i = 0; i < m; ++i) {
      double s = 0, s_abs = 0;
      for (Eigen::Index p = 0; p < k; ++p) {
        s += op_a(i, p) * op_b(p, j);
        s_abs += std::abs(op_a(i, p) * op_b(p, j));
      }
      ref(i, j) = s;
      abs_ref(i, j) = s_abs;
    }
  const double eps = std::numeric_limits<float>::epsilon() * double(k + 2);
  const ConstMap am(a.data(), a.rows, a.cols), bm(b.data(), b.rows, b.cols);

  INFO("kernel=" << int(kernel) << " m=" << m << " n=" << n << " k=" << k << " trans_a=" << ta << " trans_b=" << tb);
  std::vector<float> results;
  for (const bool accumulate : {false, true}) {
    INFO("accumulate=" << accumulate);
    Stored c(m, n, kGuard);
    for (Eigen::Index i = 0; i < m * n; ++i) c.data()[i] = accumulate ? c0.data()[i] : kNan;  // overwrite must not read C
    gemm.run(kernel, Map(c.data(), m, n), am, ta, bm, tb, accumulate);
    CHECK(gemm.last_kernel() == (Gemm<float>::kernel_for(m, n, k) == GemmKernel::eigen ? GemmKernel::eigen : kernel));
    results.insert(results.end(), c.data(), c.data() + m * n);
    double worst = 0;  // largest error in units of the entry's tolerance
    for (Eigen::Index j = 0; j < n; ++j)
      for (Eigen::Index i = 0; i < m; ++i) {
        const double base = accumulate ? double(c0(i, j)) : 0.0;
        const double err = std::abs(double(c(i, j)) - (ref(i, j) + base));
        const double tol = eps * (abs_ref(i, j) + std::abs(base)) + 1e-30;
        worst = std::isnan(err) ? std::numeric_limits<double>::infinity() : std::max(worst, err / tol);
      }
    CHECK(worst <= 1.0);
    CHECK(c.pad_intact(kGuard));
  }
  return results;
}

// The kernels this CPU runs, Eigen's first.
std::vector<GemmKernel> runnable_kernels() {
  std::vector<GemmKernel> kernels;
  for (const GemmKernel k : {GemmKernel::eigen, GemmKernel::avx2, GemmKernel::avx512})
    if (Gemm<float>::cpu_runs(k)) kernels.push_back(k);
  return kernels;
}

// Bitwise equality of two results (NaN included), so that a mismatch names no tolerance.
bool same_bits(const std::vector<float>& x, const std::vector<float>& y) {
  return x.size() == y.size() && std::memcmp(x.data(), y.data(), x.size() * sizeof(float)) == 0;
}

// One Gemm object runs every kernel in turn, so the kernels share (and must not corrupt) its
// buffers; cider's kernels (all but Eigen's) must agree bit for bit.
void check_all_transposes(Gemm<float>& gemm, Eigen::Index m, Eigen::Index n, Eigen::Index k) {
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      std::optional<std::vector<float>> first_of_ciders;
      for (const GemmKernel kernel : runnable_kernels()) {
        const std::vector<float> c = check_product(gemm, kernel, m, n, k, ta, tb, unsigned(m * 7919 + n * 104729 + k * 31 + ta * 2 + tb));
        if (kernel == GemmKernel::eigen) continue;
        if (!first_of_ciders) first_of_ciders = c;
        INFO("kernel " << int(kernel) << " against cider's first, m=" << m << " n=" << n << " k=" << k << " trans_a=" << ta
                       << " trans_b=" << tb);
        CHECK(same_bits(c, *first_of_ciders));
      }
    }
}

// The flags of the first "flags" line of /proc/cpuinfo (an x86-64 Linux CPU), read independently
// of the check in gemm.hpp; nullopt where there is no such file.
std::optional<std::vector<std::string>> cpuinfo_flags() {
  std::ifstream in("/proc/cpuinfo");
  if (!in) return std::nullopt;
  std::vector<std::string> flags;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("flags", 0) != 0) continue;
    std::istringstream words(line);
    for (std::string w; words >> w;) flags.push_back(w);
    break;
  }
  return flags;
}

}  // namespace

TEST_CASE("Gemm<float> picks the widest of cider's kernels the CPU lists") {
  const std::optional<std::vector<std::string>> flags = cpuinfo_flags();
  if (!flags) {
    MESSAGE("no /proc/cpuinfo: the CPU's features are unknown here");
    return;
  }
  auto listed = [&](const char* f) { return std::find(flags->begin(), flags->end(), f) != flags->end(); };
  const bool avx512 = CIDER_GEMM_AVX512 && listed("avx512f"), avx2 = CIDER_GEMM_AVX2 && listed("avx2") && listed("fma");
  CHECK(Gemm<float>::cpu_runs(GemmKernel::avx512) == avx512);
  CHECK(Gemm<float>::cpu_runs(GemmKernel::avx2) == avx2);
  CHECK(Gemm<float>::cpu_runs(GemmKernel::eigen));
  const GemmKernel widest = avx512 ? GemmKernel::avx512 : avx2 ? GemmKernel::avx2 : GemmKernel::eigen;
  MESSAGE("this CPU's kernel: " << std::string(avx512 ? "AVX-512" : avx2 ? "AVX2" : "Eigen's"));
  CHECK(Gemm<float>::kernel_for(256, 256, 256) == widest);
  CHECK(Gemm<float>::kernel_for(2, 2, 16) == widest);
  CHECK(Gemm<float>::kernel_for(12, 256, 64) == widest);
  CHECK(Gemm<double>::kernel_for(256, 256, 256) == GemmKernel::eigen);
  // Matrix-vector and outer products stay on Eigen's expression path.
  CHECK(Gemm<float>::kernel_for(1, 256, 256) == GemmKernel::eigen);
  CHECK(Gemm<float>::kernel_for(256, 1, 256) == GemmKernel::eigen);
  CHECK(Gemm<float>::kernel_for(256, 256, 1) == GemmKernel::eigen);
  CHECK(Gemm<float>::kernel_for(256, 256, 0) == GemmKernel::eigen);
}

TEST_CASE("Gemm<float>::run takes the kernel kernel_for() names; Eigen's sums in another order than cider's") {
  // k = 1000 runs in cider's blocks of 250 and in Eigen's own blocks: the bits of Eigen's product
  // differ from cider's kernels', which agree with each other.
  const Eigen::Index m = 40, n = 30, k = 1000;
  const Mf a = Mf::Random(m, k), b = Mf::Random(k, n);
  Gemm<float> gemm;
  auto product = [&](std::optional<GemmKernel> kernel) {
    Mf c(m, n);
    const Map cm(c.data(), m, n);
    const ConstMap am(a.data(), m, k), bm(b.data(), k, n);
    if (kernel) gemm.run(*kernel, cm, am, false, bm, false, false);
    else gemm.run(cm, am, false, bm, false, false);
    return c;
  };
  const Mf via_run = product(std::nullopt);
  CHECK(gemm.last_kernel() == Gemm<float>::kernel_for(m, n, k));
  CHECK(via_run == product(Gemm<float>::kernel_for(m, n, k)));
  const Mf eigens = product(GemmKernel::eigen);
  CHECK(gemm.last_kernel() == GemmKernel::eigen);
  for (const GemmKernel kernel : runnable_kernels()) {
    if (kernel == GemmKernel::eigen) continue;
    INFO("kernel " << int(kernel));
    const Mf ciders = product(kernel);
    CHECK(gemm.last_kernel() == kernel);
    CHECK(ciders != eigens);
  }
  // A matrix-vector product takes Eigen's expression path whatever kernel is asked for.
  Mf c(m, 1);
  gemm.run(runnable_kernels().back(), Map(c.data(), m, 1), ConstMap(a.data(), m, k), false, ConstMap(b.data(), k, 1), false, false);
  CHECK(gemm.last_kernel() == GemmKernel::eigen);
}

TEST_CASE("Gemm::run refuses a kernel the CPU or the scalar type does not have") {
  const Mf a = Mf::Random(40, 40);
  Mf c(40, 40);
  Gemm<float> gemm;
  for (const GemmKernel kernel : {GemmKernel::avx2, GemmKernel::avx512})
    if (!Gemm<float>::cpu_runs(kernel))
      CHECK_THROWS_AS(gemm.run(kernel, Map(c.data(), 40, 40), ConstMap(a.data(), 40, 40), false, ConstMap(a.data(), 40, 40), false, false),
                      std::invalid_argument);
  using GemmD = Gemm<double>;
  const Md ad = Md::Random(40, 40);
  Md cd(40, 40);
  GemmD gemm_d;
  const GemmD::ConstMap adm(ad.data(), 40, 40);
  CHECK_THROWS_AS(gemm_d.run(GemmKernel::avx2, GemmD::Map(cd.data(), 40, 40), adm, false, adm, false, false), std::invalid_argument);
  gemm_d.run(GemmKernel::eigen, GemmD::Map(cd.data(), 40, 40), adm, false, adm, false, false);
  CHECK((cd - ad * ad).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("Gemm<float> with an empty inner dimension writes zeros or leaves C alone") {
  Gemm<float> gemm;
  const Mf a(40, 0), b(0, 30);
  Mf c = Mf::Constant(40, 30, 2.f);
  gemm.run(Map(c.data(), 40, 30), ConstMap(a.data(), 40, 0), false, ConstMap(b.data(), 0, 30), false, true);
  CHECK(c == Mf::Constant(40, 30, 2.f));
  gemm.run(Map(c.data(), 40, 30), ConstMap(a.data(), 40, 0), false, ConstMap(b.data(), 0, 30), false, false);
  CHECK(c == Mf::Zero(40, 30));
}

TEST_CASE("Gemm<float> matches a double product for every row count 1..70") {
  Gemm<float> gemm;
  for (Eigen::Index m = 1; m <= 70; ++m)
    for (const Eigen::Index n : {1, 2, 11, 12, 13, 25})
      for (const Eigen::Index k : {1, 2, 6, 17, 64}) check_all_transposes(gemm, m, n, k);
}

TEST_CASE("Gemm<float> matches a double product for every column count 1..70") {
  Gemm<float> gemm;
  for (Eigen::Index n = 1; n <= 70; ++n)
    for (const Eigen::Index m : {2, 5, 16, 17, 32, 33, 70})
      for (const Eigen::Index k : {3, 70}) check_all_transposes(gemm, m, n, k);
}

TEST_CASE("Gemm<float> matches a double product for every inner size 1..70 and the networks' sizes") {
  Gemm<float> gemm;
  for (Eigen::Index k = 1; k <= 70; ++k)
    for (const auto& [m, n] : {std::pair<Eigen::Index, Eigen::Index>{33, 13}, {12, 25}, {48, 8}}) check_all_transposes(gemm, m, n, k);
  for (const Eigen::Index k : {127, 129, 256, 262, 300}) check_all_transposes(gemm, 37, 29, k);
}

TEST_CASE("Gemm<float> matches a double product on large and blocked shapes") {
  Gemm<float> gemm;
  // Network shapes, non-multiples of the tile sizes, and sizes beyond one block of rows (256),
  // inner indices (320) and columns (3072).
  for (const auto& [m, n, k] : {std::tuple<Eigen::Index, Eigen::Index, Eigen::Index>{256, 256, 256}, {256, 128, 64}, {12, 256, 256},
                                {256, 256, 12}, {256, 256, 6}, {6, 256, 256}, {256, 6, 256}, {127, 129, 262}, {129, 127, 300},
                                {262, 300, 129}, {300, 262, 70}, {600, 70, 700}, {20, 3100, 9}, {45, 3085, 2}})
    check_all_transposes(gemm, m, n, k);
}

TEST_CASE("Gemm<float> on column blocks of a larger matrix, as linear_concat uses it") {
  // W = [W1 W2] (out x (in1 + in2)); dW2 += dY X2^T is written into the second column block and
  // must leave the first one alone; y += W2 X2 reads W2 from inside W.
  for (const GemmKernel kernel : runnable_kernels()) {
    INFO("kernel=" << int(kernel));
    Gemm<float> gemm;
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    const Eigen::Index out = 70, in1 = 64, in2 = 6, batch = 129;
    Mf w = Mf::NullaryExpr(out, in1 + in2, [&] { return u(rng); });
    const Mf dy = Mf::NullaryExpr(out, batch, [&] { return u(rng); });
    const Mf x2 = Mf::NullaryExpr(in2, batch, [&] { return u(rng); });
    const Mf w1 = w.leftCols(in1);
    Mf dw = w;
    gemm.run(kernel, Map(dw.data() + out * in1, out, in2), ConstMap(dy.data(), out, batch), false, ConstMap(x2.data(), in2, batch),
             true, false);
    CHECK(dw.leftCols(in1) == w1);
    const Md expected_dw2 = dy.cast<double>() * x2.cast<double>().transpose();
    CHECK((dw.rightCols(in2).cast<double>() - expected_dw2).cwiseAbs().maxCoeff() < 1e-5 * batch);

    Mf y = Mf::Zero(out, batch);
    gemm.run(kernel, Map(y.data(), out, batch), ConstMap(w.data() + out * in1, out, in2), false, ConstMap(x2.data(), in2, batch),
             false, true);
    const Md expected_y = w.rightCols(in2).cast<double>() * x2.cast<double>();
    CHECK((y.cast<double>() - expected_y).cwiseAbs().maxCoeff() < 1e-5 * in2);
  }
}
