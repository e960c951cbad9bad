#pragma once
// The report of one continual run (report.json) and the summary of several runs (methods x
// seeds) as a JSON table: the numbers only. Pictures and Markdown are drawn from them in the tools
// layer (cider/tools/report_figures.hpp). Derived metrics (A_k, forgetting, LIBERO, forward
// transfer) are written for readers but recomputed, not read back, when a report is loaded.

#include "cider/core/fields_json.hpp"
#include "cider/eval/metrics.hpp"
#include "cider/detail/fs.hpp"
#include "cider/version.hpp"

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

// The build that produced a report: compiler, language standard, nlohmann_json version.
inline json build_info() {
#if defined(__clang__)
  const std::string compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  const std::string compiler = "gcc " __VERSION__;
#else
  const std::string compiler = "unknown";
#endif
  return {{"compiler", compiler},
          {"cplusplus", long(__cplusplus)},
          {"nlohmann_json", std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." + std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
                                std::to_string(NLOHMANN_JSON_VERSION_PATCH)}};
}

// What happened during one stage (learning one task).
struct StageRecord {
  // Success on the stage's task against env steps since the stage start (may be empty); its first
  // point at step 0 (the policy before training) makes it LIBERO's FWT curve as well.
  LearningCurve curve;
  double step_budget = 0;          // the stage's env-step budget (0: unknown; needed for forward transfer)
  double wall_time_s = 0;
  std::int64_t env_steps = 0;
  std::int64_t interventions = 0;  // operator interventions (steps taken over)
  std::int64_t eval_episodes = 0;  // evaluation episodes spent (learning curve and success matrix)
  // Per earlier task: mean KL(policy || teacher) on its archived states at the stage's end, for
  // methods that distil from a frozen teacher (empty otherwise).
  std::vector<double> teacher_kl;
  // Env steps of the periodic evaluation whose parameters the stage handed over instead of its
  // last ones (TrainerConfig::restore_best); -1: its last parameters.
  std::int64_t handed_over_at = -1;

  template <class Self, class Visit>  // core/config_fields.hpp; report.json adds the stage's task name
  static void fields(Self& s, Visit& v) {
    v.value("learning_curve", s.curve);
    v.value("step_budget", s.step_budget);
    v.value("wall_time_s", s.wall_time_s);
    v.value("env_steps", s.env_steps);
    v.value("interventions", s.interventions);
    v.value("evaluation_episodes", s.eval_episodes);
    v.omit_if("teacher_kl", s.teacher_kl, {});
    v.omit_if("handed_over_at", s.handed_over_at, std::int64_t(-1));
  }
};

// One run of one method on one task sequence.
struct RunReport {
  std::string method;
  std::string label;  // how summaries and pictures name the run (e.g. an ablation); empty: method
  const std::string& name() const { return label.empty() ? method : label; }
  json config = json::object();
  std::vector<std::uint64_t> seeds;
  std::string library_version = CIDER_VERSION_STRING;
  json build = build_info();
  std::vector<std::string> task_names;  // in learning order
  SuccessMatrix success;                // num_tasks() == task_names.size()
  std::vector<StageRecord> stages;      // one per stage run so far (<= number of tasks)
  // Optional single-task reference curves (task trained from scratch), one per task, for
  // Continual World forward transfer; empty when not measured.
  std::vector<LearningCurve> reference_curves;

  // The stored fields of report.json; the schema, the success matrix and the derived metrics are
  // written by to_json around them.
  template <class Self, class Visit>
  static void fields(Self& r, Visit& v) {
    v.value("method", r.method);
    v.optional("label", r.label);  // absent in reports written before labels
    v.value("library_version", r.library_version);
    v.value("build", r.build);
    v.value("seeds", r.seeds);
    v.value("config", r.config);
    v.value("tasks", r.task_names);
    v.value("stages", r.stages);
    v.omit_if("reference_curves", r.reference_curves, {});
  }
};

// Throws std::invalid_argument naming the first inconsistent field of `r`.
inline void validate(const RunReport& r) {
  const std::size_t T = r.task_names.size();
  if (T == 0) throw std::invalid_argument("RunReport: task_names is empty");
  if (r.success.num_tasks() != int(T))
    throw std::invalid_argument("RunReport: success has " + std::to_string(r.success.num_tasks()) + " tasks but task_names has " +
                                std::to_string(T));
  if (r.stages.size() > T)
    throw std::invalid_argument("RunReport: stages has " + std::to_string(r.stages.size()) + " records for " + std::to_string(T) + " tasks");
  for (std::size_t k = 0; k < r.stages.size(); ++k) {
    const StageRecord& s = r.stages[k];
    const std::string at = "RunReport: stages[" + std::to_string(k) + "]";
    if (!s.curve.steps.empty() || !s.curve.success.empty()) validate_curve(s.curve, at + ".curve");
    if (!(s.step_budget >= 0) || !std::isfinite(s.step_budget)) throw std::invalid_argument(at + ".step_budget must be >= 0");
    if (s.step_budget > 0 && !s.curve.steps.empty() && s.curve.steps.back() > s.step_budget)
      throw std::invalid_argument(at + ".curve: last step " + std::to_string(s.curve.steps.back()) + " exceeds step_budget " +
                                  std::to_string(s.step_budget));
    if (!(s.wall_time_s >= 0) || !std::isfinite(s.wall_time_s)) throw std::invalid_argument(at + ".wall_time_s must be >= 0");
    if (s.env_steps < 0 || s.interventions < 0 || s.eval_episodes < 0)
      throw std::invalid_argument(at + ": env_steps, interventions and eval_episodes must be >= 0");
  }
  if (!r.reference_curves.empty() && r.reference_curves.size() != T)
    throw std::invalid_argument("RunReport: reference_curves has " + std::to_string(r.reference_curves.size()) +
                                " curves, expected none or one per task (" + std::to_string(T) + ")");
  for (std::size_t i = 0; i < r.reference_curves.size(); ++i)
    validate_curve(r.reference_curves[i], "RunReport: reference_curves[" + std::to_string(i) + "]");
}

namespace detail {

// The header of report.json.
struct ReportSchema {
  std::string schema;
  int schema_version = 0;

  template <class Self, class Visit>
  static void fields(Self& s, Visit& v) {
    v.value("schema", s.schema);
    v.value("schema_version", s.schema_version);
  }
};

inline json number_or_null(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

inline json interval_to_json(const ConfidenceInterval& ci) {
  return {{"estimate", ci.estimate}, {"lower", ci.lower}, {"upper", ci.upper}, {"level", ci.level}};
}

// Rethrows the std::invalid_argument of f as std::runtime_error prefixed with `where`.
template <class F>
auto with_context(const std::string& where, F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(where + ": " + e.what());
  }
}

}  // namespace detail

// Continual World forward transfer FT_k of every stage k with a curve, a step budget and a
// reference curve; NaN for the other stages. Empty when the report has no reference curves.
inline std::vector<double> forward_transfers(const RunReport& r) {
  std::vector<double> ft;
  if (r.reference_curves.empty()) return ft;
  for (std::size_t k = 0; k < r.stages.size(); ++k) {
    const StageRecord& s = r.stages[k];
    ft.push_back(s.curve.steps.empty() || s.step_budget <= 0 ? std::nan("") : forward_transfer(s.curve, r.reference_curves[k], s.step_budget));
  }
  return ft;
}

// LIBERO metrics of a finished run: FWT from the stage learning curves when every stage has
// one, else from the diagonal (see libero_metrics). `from_curves` tells which.
inline LiberoMetrics libero_metrics(const RunReport& r, bool* from_curves = nullptr) {
  bool curves = r.stages.size() == r.task_names.size();
  for (const StageRecord& s : r.stages) curves = curves && !s.curve.success.empty();
  if (from_curves) *from_curves = curves;
  if (!curves) return libero_metrics(r.success);
  std::vector<std::vector<double>> c;
  for (const StageRecord& s : r.stages) c.push_back(s.curve.success);
  return libero_metrics(r.success, c);
}

// The report as JSON (schema "cider.run_report", version 1), with the derived metrics; validates first.
inline json to_json(const RunReport& r) {
  validate(r);
  const SuccessMatrix& S = r.success;
  const int T = S.num_tasks();
  json sets = json::array(), means = json::array(), stds = json::array();
  for (int i = 0; i < T; ++i) {
    json srow = json::array(), mrow = json::array(), drow = json::array();
    for (int k = 0; k < T; ++k) {
      const bool has = S.has(i, k);
      srow.push_back(has ? json(S.sets(i, k)) : json(nullptr));
      mrow.push_back(has ? json(S.mean(i, k)) : json(nullptr));
      drow.push_back(has ? json(S.stddev(i, k)) : json(nullptr));
    }
    sets.push_back(srow), means.push_back(mrow), stds.push_back(drow);
  }
  const int done = S.completed_stages();
  json stage_avg = json::array(), stage_std = json::array();
  for (int k = 0; k < done; ++k) stage_avg.push_back(S.stage_average(k)), stage_std.push_back(S.stage_average_std(k));

  json j = write_fields(r);
  json totals = {{"wall_time_s", 0.0}, {"env_steps", 0}, {"interventions", 0}, {"evaluation_episodes", 0}};
  for (std::size_t k = 0; k < r.stages.size(); ++k) {
    const StageRecord& s = r.stages[k];
    j["stages"][k]["task"] = r.task_names[k];
    totals["wall_time_s"] = totals["wall_time_s"].get<double>() + s.wall_time_s;
    totals["env_steps"] = totals["env_steps"].get<std::int64_t>() + s.env_steps;
    totals["interventions"] = totals["interventions"].get<std::int64_t>() + s.interventions;
    totals["evaluation_episodes"] = totals["evaluation_episodes"].get<std::int64_t>() + s.eval_episodes;
  }

  j["schema"] = "cider.run_report";
  j["schema_version"] = 1;
  j["evaluation"] = write_fields(S.protocol());
  j["success_matrix"] = {{"layout", "rows: task i, columns: stage k, null: not measured (i > k or pending)"},
                         {"sets", sets}, {"mean", means}, {"std", stds}};
  j["completed_stages"] = done;
  j["stage_average"] = stage_avg;
  j["stage_average_std"] = stage_std;
  j["totals"] = totals;
  if (done == T) {
    j["final_average"] = S.final_average();
    j["final_average_ci"] = detail::interval_to_json(bootstrap_mean_ci(S.stage_average_sets(T - 1)));
  } else {
    j["final_average"] = nullptr;
    j["final_average_ci"] = nullptr;
  }
  // Forgetting relative to the last completed stage.
  if (done > 0) {
    j["forgetting"] = S.forgetting_all(done - 1);
    j["mean_forgetting"] = S.mean_forgetting(done - 1);
  } else {
    j["forgetting"] = json::array();
    j["mean_forgetting"] = nullptr;
  }
  if (done == T) {
    bool from_curves = false;
    const LiberoMetrics l = libero_metrics(r, &from_curves);
    j["libero"] = {{"fwt", l.fwt}, {"nbt", l.nbt}, {"auc", l.auc}, {"fwt_k", l.fwt_k}, {"nbt_k", l.nbt_k}, {"auc_k", l.auc_k},
                   {"fwt_from", from_curves ? "learning_curves" : "diagonal"}};
  } else {
    j["libero"] = nullptr;
  }
  if (!r.reference_curves.empty()) {
    json ft = json::array();
    std::vector<double> finite;
    for (double v : forward_transfers(r)) {
      ft.push_back(detail::number_or_null(v));
      if (std::isfinite(v)) finite.push_back(v);
    }
    j["forward_transfer"] = ft;
    j["mean_forward_transfer"] = finite.empty() ? json(nullptr) : json(mean_of(finite));
  }
  return j;
}

// Reads a report written by to_json (derived fields are ignored and recomputed); errors name
// `where` and the field.
inline RunReport run_report_from_json(const json& j, const std::string& where = "run report") {
  detail::ReportSchema header;
  read_record(j, where, header);
  if (header.schema != "cider.run_report")
    throw std::runtime_error(where + ": field 'schema': expected \"cider.run_report\", found \"" + header.schema + "\"");
  if (header.schema_version != 1)
    throw std::runtime_error(where + ": field 'schema_version': expected 1, found " + std::to_string(header.schema_version));
  RunReport r;
  read_record(j, where, r);
  EvalProtocol protocol;
  config_value_from_json(json_member(j, "evaluation", where), protocol, where + ": evaluation");
  const int T = int(r.task_names.size());
  const std::string mwhere = where + ": success_matrix";
  const json& sets = json_member(json_member(j, "success_matrix", where), "sets", mwhere);
  if (!sets.is_array() || int(sets.size()) != T)
    throw std::runtime_error(mwhere + ": field 'sets': expected " + std::to_string(T) + " rows (one per task)");
  r.success = detail::with_context(where, [&] { return SuccessMatrix(T, protocol); });
  for (int i = 0; i < T; ++i) {
    const json& row = sets[std::size_t(i)];
    if (!row.is_array() || int(row.size()) != T)
      throw std::runtime_error(mwhere + ".sets[" + std::to_string(i) + "]: expected " + std::to_string(T) + " entries (one per stage)");
    for (int k = 0; k < T; ++k) {
      const json& e = row[std::size_t(k)];
      if (e.is_null()) continue;
      const std::string at = mwhere + ".sets[" + std::to_string(i) + "][" + std::to_string(k) + "]";
      if (!e.is_array()) throw std::runtime_error(at + ": expected an array of per-set rates or null");
      std::vector<double> v;
      for (const json& x : e) {
        if (!x.is_number()) throw std::runtime_error(at + ": expected numbers, found " + x.dump());
        v.push_back(x.get<double>());
      }
      detail::with_context(at, [&] { r.success.set(i, k, v); return 0; });
    }
  }
  detail::with_context(where, [&] { validate(r); return 0; });
  return r;
}

// Writes dir/report.json atomically; creates dir if needed.
inline void write_report_json(const RunReport& r, const std::filesystem::path& dir) {
  const json j = to_json(r);
  std::filesystem::create_directories(dir);
  write_json_file(dir / "report.json", j);
}

// Reads dir/report.json (or the file itself when `path` is not a directory).
inline RunReport read_report(const std::filesystem::path& path) {
  const std::filesystem::path file = std::filesystem::is_directory(path) ? path / "report.json" : path;
  return run_report_from_json(read_json_file(file), file.string());
}

namespace detail {

struct MeanStd {
  double mean = std::nan(""), std = std::nan("");
};

// Mean ± std of one quantity of a method: over its runs when it has several (spread over
// seeds), else over the single run's evaluation sets.
template <class PerRun, class PerSet>
MeanStd spread_of(const std::vector<const RunReport*>& runs, PerRun&& per_run, PerSet&& per_set) {
  if (runs.size() == 1) {
    const std::vector<double> v = per_set(*runs[0]);
    return {mean_of(v), std_of(v)};
  }
  std::vector<double> v;
  for (const RunReport* r : runs) v.push_back(per_run(*r));
  return {mean_of(v), std_of(v)};
}

inline json mean_std_json(const MeanStd& m) { return {{"mean", number_or_null(m.mean)}, {"std", number_or_null(m.std)}}; }

}  // namespace detail

// Summarises runs grouped by name() (label, else method; in order of first appearance) as a JSON
// table (cider/tools/report_figures.hpp draws it as Markdown and SVG); all runs must share the
// task sequence. Spreads are std over seeds for methods with several runs, else over the
// evaluation sets of the single run (the paper's table); `spread` in the table says which.
// The final average's interval is a percentile bootstrap over the same values.
inline json summarize(const std::vector<RunReport>& runs, const BootstrapOptions& bootstrap = {}) {
  using detail::MeanStd;
  if (runs.empty()) throw std::invalid_argument("summarize: runs is empty");
  for (std::size_t n = 0; n < runs.size(); ++n) {
    validate(runs[n]);
    if (runs[n].task_names != runs[0].task_names)
      throw std::invalid_argument("summarize: runs[" + std::to_string(n) + "] (" + runs[n].name() +
                                  ") has a different task sequence from runs[0]");
  }
  std::vector<std::string> methods;
  std::map<std::string, std::vector<const RunReport*>> by_method;
  for (const RunReport& r : runs) {
    if (by_method.find(r.name()) == by_method.end()) methods.push_back(r.name());
    by_method[r.name()].push_back(&r);
  }
  const std::vector<std::string>& tasks = runs[0].task_names;
  const int T = int(tasks.size());

  json table = {{"tasks", tasks}, {"ci_level", bootstrap.level}, {"methods", json::array()}};

  for (const std::string& method : methods) {
    const std::vector<const RunReport*>& rs = by_method[method];
    int done = T;
    for (const RunReport* r : rs) done = std::min(done, r->success.completed_stages());
    const std::string spread = rs.size() > 1 ? "seeds" : "evaluation_sets";
    std::vector<std::uint64_t> seeds;
    for (const RunReport* r : rs) seeds.insert(seeds.end(), r->seeds.begin(), r->seeds.end());

    const std::size_t n = static_cast<std::size_t>(T);
    std::vector<MeanStd> a(n);
    for (int k = 0; k < done; ++k)
      a[std::size_t(k)] = detail::spread_of(
          rs, [k](const RunReport& r) { return r.success.stage_average(k); },
          [k](const RunReport& r) { return r.success.stage_average_sets(k); });
    json s_mean = json::array(), s_std = json::array();
    std::vector<std::vector<MeanStd>> s(n, std::vector<MeanStd>(n));
    for (int i = 0; i < T; ++i) {
      json mrow = json::array(), drow = json::array();
      for (int k = 0; k < T; ++k) {
        bool all = i <= k;
        for (const RunReport* r : rs) all = all && r->success.has(i, k);
        if (all)
          s[std::size_t(i)][std::size_t(k)] = detail::spread_of(
              rs, [i, k](const RunReport& r) { return r.success.mean(i, k); },
              [i, k](const RunReport& r) { return r.success.sets(i, k); });
        mrow.push_back(detail::number_or_null(s[std::size_t(i)][std::size_t(k)].mean));
        drow.push_back(detail::number_or_null(s[std::size_t(i)][std::size_t(k)].std));
      }
      s_mean.push_back(mrow), s_std.push_back(drow);
    }
    json final_json = nullptr;
    if (done == T) {
      std::vector<double> finals;
      if (rs.size() == 1) finals = rs[0]->success.stage_average_sets(T - 1);
      else
        for (const RunReport* r : rs) finals.push_back(r->success.final_average());
      const ConfidenceInterval ci = bootstrap_mean_ci(finals, bootstrap);
      final_json = detail::mean_std_json(a[std::size_t(T - 1)]);
      final_json["ci"] = detail::interval_to_json(ci);
    }
    json a_json = {{"mean", json::array()}, {"std", json::array()}};
    for (int k = 0; k < done; ++k) {
      a_json["mean"].push_back(a[std::size_t(k)].mean);
      a_json["std"].push_back(a[std::size_t(k)].std);
    }
    table["methods"].push_back({{"method", method},
                                {"runs", rs.size()},
                                {"seeds", seeds},
                                {"spread", spread},
                                {"completed_stages", done},
                                {"stage_average", a_json},
                                {"final_average", final_json},
                                {"success_matrix", {{"mean", s_mean}, {"std", s_std}}}});
  }
  return table;
}

}  // namespace cider
