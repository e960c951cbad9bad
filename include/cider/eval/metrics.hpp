#pragma once
// Continual-learning metrics on plain data: the lower-triangular success matrix of the paper
// (S[i][k] = success of the stage-k policy on task i, i <= k, each entry measured as several
// evaluation sets), the stage average A_k and the final average A_T; Continual World's forgetting
// and forward transfer; LIBERO's FWT / NBT / AUC; percentile-bootstrap confidence intervals.
// Indices are 0-based (task i, stage k; stage k learns task k). Success rates are in [0, 1].
// Bad input throws std::invalid_argument naming the argument.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace cider {

namespace detail {

inline std::string entry_name(int task, int stage) {
  return "S[" + std::to_string(task) + "][" + std::to_string(stage) + "]";
}

inline void check_rate(double v, const std::string& what) {
  if (std::isnan(v)) throw std::invalid_argument(what + " is NaN");
  if (!(v >= 0.0 && v <= 1.0)) throw std::invalid_argument(what + " = " + std::to_string(v) + " is outside [0, 1]");
}

}  // namespace detail

// Mean of `values`; throws on an empty vector.
inline double mean_of(const std::vector<double>& values) {
  if (values.empty()) throw std::invalid_argument("mean_of: values is empty");
  double s = 0;
  for (double v : values) s += v;
  return s / double(values.size());
}

// Sample standard deviation (divisor n - 1) of `values`; 0 for a single value. This is the spread
// reported as "± std" everywhere in cider (over evaluation sets or over training seeds).
inline double std_of(const std::vector<double>& values) {
  const double m = mean_of(values);
  if (values.size() < 2) return 0.0;
  double s = 0;
  for (double v : values) s += (v - m) * (v - m);
  return std::sqrt(s / double(values.size() - 1));
}

// How each success-matrix entry is measured: `sets` independent evaluation sets of
// `episodes_per_set` episodes each (the paper: 5 x 20, deterministic action).
struct EvalProtocol {
  int sets = 5;
  int episodes_per_set = 20;

  template <class Self, class Visit>  // core/config_fields.hpp
  static void fields(Self& p, Visit& v) {
    v.value("sets", p.sets);
    v.value("episodes_per_set", p.episodes_per_set);
  }
};

// The continual-evaluation matrix S[i][k] for T tasks, i <= k < T, each measured entry holding
// its per-set success rates. Entries are unmeasured until set; metrics that need an unmeasured
// entry throw naming it.
class SuccessMatrix {
 public:
  SuccessMatrix() = default;
  explicit SuccessMatrix(int num_tasks, EvalProtocol protocol = {}) : num_tasks_(num_tasks), protocol_(protocol) {
    if (num_tasks <= 0) throw std::invalid_argument("SuccessMatrix: num_tasks must be positive, got " + std::to_string(num_tasks));
    if (protocol.sets <= 0) throw std::invalid_argument("SuccessMatrix: protocol.sets must be positive");
    if (protocol.episodes_per_set <= 0) throw std::invalid_argument("SuccessMatrix: protocol.episodes_per_set must be positive");
    sets_.assign(std::size_t(num_tasks) * std::size_t(num_tasks), {});
  }

  // A matrix with one evaluation set per entry from a square table of rates (rows = tasks i,
  // columns = stages k). Entries with i > k must be NaN (not measured); entries with i <= k must
  // be rates in [0, 1].
  static SuccessMatrix from_rates(const std::vector<std::vector<double>>& rates, int episodes_per_set = 20) {
    const int n = int(rates.size());
    if (n == 0) throw std::invalid_argument("SuccessMatrix::from_rates: rates is empty");
    SuccessMatrix m(n, EvalProtocol{1, episodes_per_set});
    for (int i = 0; i < n; ++i) {
      if (int(rates[std::size_t(i)].size()) != n)
        throw std::invalid_argument("SuccessMatrix::from_rates: rates is not square: row " + std::to_string(i) + " has " +
                                    std::to_string(rates[std::size_t(i)].size()) + " entries, expected " + std::to_string(n));
      for (int k = 0; k < n; ++k) {
        const double v = rates[std::size_t(i)][std::size_t(k)];
        if (i > k) {
          if (!std::isnan(v))
            throw std::invalid_argument("SuccessMatrix::from_rates: rates " + detail::entry_name(i, k) +
                                        " is set but task i is not seen at stage k (i > k); use NaN");
        } else {
          m.set(i, k, {v});
        }
      }
    }
    return m;
  }

  int num_tasks() const { return num_tasks_; }
  const EvalProtocol& protocol() const { return protocol_; }

  // Records the per-set success rates of entry (task, stage); exactly protocol().sets values.
  void set(int task, int stage, std::vector<double> set_rates) {
    check_index(task, stage, "set");
    const std::string name = detail::entry_name(task, stage);
    if (int(set_rates.size()) != protocol_.sets)
      throw std::invalid_argument("SuccessMatrix::set: set_rates for " + name + " has " + std::to_string(set_rates.size()) +
                                  " values, expected protocol.sets = " + std::to_string(protocol_.sets));
    for (std::size_t j = 0; j < set_rates.size(); ++j)
      detail::check_rate(set_rates[j], "SuccessMatrix::set: set_rates[" + std::to_string(j) + "] of " + name);
    at(task, stage) = std::move(set_rates);
  }

  // Records entry (task, stage) from success counts per set (each out of protocol().episodes_per_set).
  void set_counts(int task, int stage, const std::vector<int>& successes) {
    std::vector<double> rates;
    for (std::size_t j = 0; j < successes.size(); ++j) {
      if (successes[j] < 0 || successes[j] > protocol_.episodes_per_set)
        throw std::invalid_argument("SuccessMatrix::set_counts: successes[" + std::to_string(j) + "] of " +
                                    detail::entry_name(task, stage) + " = " + std::to_string(successes[j]) +
                                    " is outside [0, episodes_per_set = " + std::to_string(protocol_.episodes_per_set) + "]");
      rates.push_back(double(successes[j]) / protocol_.episodes_per_set);
    }
    set(task, stage, std::move(rates));
  }

  bool has(int task, int stage) const {
    return task >= 0 && stage >= 0 && task <= stage && stage < num_tasks_ && !at(task, stage).empty();
  }

  // The per-set rates of a measured entry.
  const std::vector<double>& sets(int task, int stage) const {
    check_index(task, stage, "sets");
    const std::vector<double>& v = at(task, stage);
    if (v.empty()) throw std::invalid_argument("SuccessMatrix: " + detail::entry_name(task, stage) + " is not measured");
    return v;
  }
  double mean(int task, int stage) const { return mean_of(sets(task, stage)); }
  double stddev(int task, int stage) const { return std_of(sets(task, stage)); }

  // Number of leading stages whose every entry S[0..k][k] is measured (T for a finished run).
  int completed_stages() const {
    int k = 0;
    while (k < num_tasks_ && stage_complete(k)) ++k;
    return k;
  }

  // Per-set stage averages A_k^(j) = mean over i <= k of set j of S[i][k] (set j of each task
  // paired by index; sets are independent, so the pairing changes only the spread).
  std::vector<double> stage_average_sets(int stage) const {
    check_stage(stage, "stage_average_sets");
    std::vector<double> a(std::size_t(protocol_.sets), 0.0);
    for (int i = 0; i <= stage; ++i) {
      const std::vector<double>& s = sets(i, stage);
      for (std::size_t j = 0; j < a.size(); ++j) a[j] += s[j];
    }
    for (double& v : a) v /= double(stage + 1);
    return a;
  }
  // A_k = (1 / (k + 1)) * sum over i <= k of S[i][k] (the paper's A_k with 1-based k).
  double stage_average(int stage) const { return mean_of(stage_average_sets(stage)); }
  // Std over evaluation sets of the per-set A_k.
  double stage_average_std(int stage) const { return std_of(stage_average_sets(stage)); }
  // A_0 .. A_{n-1} for the first `stages` stages (default: the completed ones).
  std::vector<double> stage_averages(int stages = -1) const {
    if (stages < 0) stages = completed_stages();
    std::vector<double> a;
    for (int k = 0; k < stages; ++k) a.push_back(stage_average(k));
    return a;
  }
  // A_T: the stage average after the last stage.
  double final_average() const { return stage_average(num_tasks_ - 1); }

  // Continual World forgetting F_i = S[i][i] - S[i][stage] (stage defaults to the last, T - 1).
  double forgetting(int task, int stage = -1) const {
    if (stage < 0) stage = num_tasks_ - 1;
    check_index(task, stage, "forgetting");
    return mean(task, task) - mean(task, stage);
  }
  // F_i for every task i < stage (stage defaults to T - 1).
  std::vector<double> forgetting_all(int stage = -1) const {
    if (stage < 0) stage = num_tasks_ - 1;
    check_stage(stage, "forgetting_all");
    std::vector<double> f;
    for (int i = 0; i < stage; ++i) f.push_back(forgetting(i, stage));
    return f;
  }
  // Mean of F_i over i < stage; 0 when stage = 0 (nothing to forget).
  double mean_forgetting(int stage = -1) const {
    const std::vector<double> f = forgetting_all(stage);
    return f.empty() ? 0.0 : mean_of(f);
  }

 private:
  bool stage_complete(int k) const {
    for (int i = 0; i <= k; ++i)
      if (at(i, k).empty()) return false;
    return true;
  }
  void check_stage(int stage, const char* fn) const {
    if (stage < 0 || stage >= num_tasks_)
      throw std::invalid_argument(std::string("SuccessMatrix::") + fn + ": stage " + std::to_string(stage) +
                                  " is outside [0, " + std::to_string(num_tasks_) + ")");
  }
  void check_index(int task, int stage, const char* fn) const {
    check_stage(stage, fn);
    if (task < 0 || task > stage)
      throw std::invalid_argument(std::string("SuccessMatrix::") + fn + ": task " + std::to_string(task) +
                                  " is not seen at stage " + std::to_string(stage) + " (need 0 <= task <= stage)");
  }
  const std::vector<double>& at(int i, int k) const { return sets_[std::size_t(i) * std::size_t(num_tasks_) + std::size_t(k)]; }
  std::vector<double>& at(int i, int k) { return sets_[std::size_t(i) * std::size_t(num_tasks_) + std::size_t(k)]; }

  int num_tasks_ = 0;
  EvalProtocol protocol_;
  std::vector<std::vector<double>> sets_;  // row-major (task, stage); empty = not measured
};

// Success on one task against environment steps since the start of its stage.
struct LearningCurve {
  std::vector<double> steps;    // strictly increasing, >= 0
  std::vector<double> success;  // in [0, 1], one per step

  template <class Self, class Visit>  // core/config_fields.hpp
  static void fields(Self& c, Visit& v) {
    v.value("env_steps", c.steps);
    v.value("success", c.success);
  }
  bool operator==(const LearningCurve& o) const { return steps == o.steps && success == o.success; }
};

// Checks `curve` (named `name` in errors): non-empty, equal lengths, increasing finite steps, rates.
inline void validate_curve(const LearningCurve& curve, const std::string& name) {
  if (curve.steps.empty()) throw std::invalid_argument(name + " is empty");
  if (curve.steps.size() != curve.success.size())
    throw std::invalid_argument(name + ": " + std::to_string(curve.steps.size()) + " steps but " +
                                std::to_string(curve.success.size()) + " success values");
  for (std::size_t j = 0; j < curve.steps.size(); ++j) {
    const std::string at = name + ".steps[" + std::to_string(j) + "]";
    if (!std::isfinite(curve.steps[j]) || curve.steps[j] < 0) throw std::invalid_argument(at + " must be finite and >= 0");
    if (j > 0 && !(curve.steps[j] > curve.steps[j - 1])) throw std::invalid_argument(at + " is not greater than the previous step");
    detail::check_rate(curve.success[j], name + ".success[" + std::to_string(j) + "]");
  }
}

// Normalised area under a learning curve over a stage budget of `budget` env steps:
// (1 / budget) * integral over [0, budget] of p(t) dt, where p interpolates the points linearly
// and is held constant before the first point and after the last (a stage stopped early on its
// success criterion keeps its final success). Points beyond the budget are an error.
inline double normalized_auc(const LearningCurve& curve, double budget, const std::string& name = "curve") {
  validate_curve(curve, name);
  if (!(budget > 0) || !std::isfinite(budget)) throw std::invalid_argument(name + ": budget must be positive and finite");
  if (curve.steps.back() > budget)
    throw std::invalid_argument(name + ": last step " + std::to_string(curve.steps.back()) + " exceeds the budget " + std::to_string(budget));
  const std::vector<double>& t = curve.steps;
  const std::vector<double>& p = curve.success;
  double area = p.front() * t.front() + p.back() * (budget - t.back());
  for (std::size_t j = 1; j < t.size(); ++j) area += 0.5 * (p[j] + p[j - 1]) * (t[j] - t[j - 1]);
  return area / budget;
}

// Continual World forward transfer FT_i = (AUC_i - AUC_i^ref) / (1 - AUC_i^ref), AUCs by
// normalized_auc over the same stage budget; `reference` is the single-task curve of task i
// trained from scratch. Throws when AUC^ref = 1 (no room for transfer).
inline double forward_transfer(const LearningCurve& curve, const LearningCurve& reference, double budget) {
  const double auc = normalized_auc(curve, budget, "forward_transfer: curve");
  const double ref = normalized_auc(reference, budget, "forward_transfer: reference");
  if (ref >= 1.0) throw std::invalid_argument("forward_transfer: reference AUC is 1, forward transfer is undefined");
  return (auc - ref) / (1.0 - ref);
}

// First step at which the curve reaches `threshold` (the paper's "steps to the success
// criterion"); a negative value when it never does.
inline double steps_to_threshold(const LearningCurve& curve, double threshold) {
  validate_curve(curve, "steps_to_threshold: curve");
  for (std::size_t j = 0; j < curve.steps.size(); ++j)
    if (curve.success[j] >= threshold) return curve.steps[j];
  return -1.0;
}

// LIBERO's metrics (Liu et al. 2023, "LIBERO: Benchmarking Knowledge Transfer for Lifelong Robot
// Learning", Sec. 5), written with c_{k,tau} = S[k][tau] = success on task k after stage tau,
// K tasks, 1-based in the formulas:
//   FWT_k = (1 / E) * sum over the E evaluated checkpoints e of stage k of c_{k,k,e}, where every
//           value from the first maximum of the stage-k learning curve on is replaced by that
//           maximum (LIBERO keeps the best checkpoint and "stops learning" there); the curve's
//           first checkpoint is the policy before training on task k (LIBERO's epoch 0), and
//           checkpoints are assumed equally spaced. Without curves FWT_k = c_{k,k}.
//   NBT_k = (1 / (K - k)) * sum_{tau = k+1..K} (c_{k,k} - c_{k,tau})          for k < K
//   AUC_k = (1 / (K - k + 1)) * (FWT_k + sum_{tau = k+1..K} c_{k,tau})
//   FWT = mean_k FWT_k (k = 1..K); AUC = mean_k AUC_k (k = 1..K);
//   NBT = mean_k NBT_k over k = 1..K-1 (NBT_K has no later stage and is left out; 0 when K = 1).
// c_{k,k} is the matrix diagonal S[k][k] (our stage-end evaluation of the kept policy).
struct LiberoMetrics {
  double fwt = 0, nbt = 0, auc = 0;
  std::vector<double> fwt_k, nbt_k, auc_k;  // nbt_k has K - 1 entries
};

// `checkpoint_success[k]`: success on task k at the evaluated checkpoints of stage k (see above).
inline LiberoMetrics libero_metrics(const SuccessMatrix& s, const std::vector<std::vector<double>>& checkpoint_success) {
  const int K = s.num_tasks();
  if (int(checkpoint_success.size()) != K)
    throw std::invalid_argument("libero_metrics: checkpoint_success has " + std::to_string(checkpoint_success.size()) +
                                " curves, expected one per task (" + std::to_string(K) + ")");
  LiberoMetrics m;
  for (int k = 0; k < K; ++k) {
    const std::vector<double>& c = checkpoint_success[std::size_t(k)];
    const std::string name = "libero_metrics: checkpoint_success[" + std::to_string(k) + "]";
    if (c.empty()) throw std::invalid_argument(name + " is empty");
    double best = -1, sum = 0;
    for (std::size_t e = 0; e < c.size(); ++e) {
      detail::check_rate(c[e], name + "[" + std::to_string(e) + "]");
      best = std::max(best, c[e]);
      sum += best;  // after the first maximum every term is the maximum
    }
    m.fwt_k.push_back(sum / double(c.size()));
    const double ckk = s.mean(k, k);
    double drop = 0, later = 0;
    for (int tau = k + 1; tau < K; ++tau) {
      drop += ckk - s.mean(k, tau);
      later += s.mean(k, tau);
    }
    if (k + 1 < K) m.nbt_k.push_back(drop / double(K - 1 - k));
    m.auc_k.push_back((m.fwt_k.back() + later) / double(K - k));
  }
  m.fwt = mean_of(m.fwt_k);
  m.auc = mean_of(m.auc_k);
  m.nbt = m.nbt_k.empty() ? 0.0 : mean_of(m.nbt_k);
  return m;
}

// LIBERO's metrics with FWT_k = c_{k,k} (no learning curves: a one-checkpoint curve per stage).
inline LiberoMetrics libero_metrics(const SuccessMatrix& s) {
  std::vector<std::vector<double>> diagonal;
  for (int k = 0; k < s.num_tasks(); ++k) diagonal.push_back({s.mean(k, k)});
  return libero_metrics(s, diagonal);
}

// A statistic's value on the data and its percentile-bootstrap interval [lower, upper].
struct ConfidenceInterval {
  double estimate = 0, lower = 0, upper = 0, level = 0;
};

struct BootstrapOptions {
  int resamples = 2000;
  double level = 0.95;
  std::uint64_t seed = 0;
};

namespace detail {
// Linear-interpolation quantile (numpy's default) of sorted values, q in [0, 1].
inline double sorted_quantile(const std::vector<double>& sorted, double q) {
  const double pos = q * double(sorted.size() - 1);
  const std::size_t lo = std::size_t(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
  return sorted[lo] + (pos - double(lo)) * (sorted[hi] - sorted[lo]);
}
}  // namespace detail

// Percentile bootstrap of statistic(values): `resamples` resamples with replacement of the same
// size, drawn with std::mt19937_64(seed) (reproducible), interval = the (1 - level) / 2 and
// (1 + level) / 2 quantiles of the resampled statistics. Statistic: double(const std::vector<double>&).
template <class Statistic>
ConfidenceInterval bootstrap_ci(const std::vector<double>& values, Statistic&& statistic, const BootstrapOptions& options = {}) {
  if (values.empty()) throw std::invalid_argument("bootstrap_ci: values is empty");
  for (std::size_t j = 0; j < values.size(); ++j)
    if (!std::isfinite(values[j])) throw std::invalid_argument("bootstrap_ci: values[" + std::to_string(j) + "] is not finite");
  if (options.resamples < 1) throw std::invalid_argument("bootstrap_ci: options.resamples must be positive");
  if (!(options.level > 0 && options.level < 1)) throw std::invalid_argument("bootstrap_ci: options.level must be in (0, 1)");
  std::mt19937_64 rng(options.seed);  // indices by rng() % n: the same on every standard library
  const std::uint64_t n = values.size();
  std::vector<double> stats(std::size_t(options.resamples));
  std::vector<double> resample(values.size());
  for (double& st : stats) {
    for (double& r : resample) r = values[std::size_t(rng() % n)];
    st = statistic(resample);
  }
  std::sort(stats.begin(), stats.end());
  ConfidenceInterval ci;
  ci.estimate = statistic(values);
  ci.level = options.level;
  ci.lower = detail::sorted_quantile(stats, (1 - options.level) / 2);
  ci.upper = detail::sorted_quantile(stats, (1 + options.level) / 2);
  return ci;
}

// Percentile-bootstrap interval of the mean (e.g. over evaluation sets or training seeds).
inline ConfidenceInterval bootstrap_mean_ci(const std::vector<double>& values, const BootstrapOptions& options = {}) {
  return bootstrap_ci(values, [](const std::vector<double>& v) { return mean_of(v); }, options);
}

}  // namespace cider
