#pragma once
// Pictures and Markdown for run reports, drawn from the numbers of cider/eval/report.hpp: a run's
// success-matrix heatmap, stage-average curve and learning curves; a summary's Markdown tables (in
// the style of the paper's "Success rates with STD" table) and its figure. The tools layer: no
// core header includes it.

#include "cider/eval/report.hpp"
#include "cider/tools/svg.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

namespace cider {

// The run's pictures: the success-matrix heatmap, its A_k curve (± std over evaluation sets) and
// the stage learning curves (with dashed single-task references when present).
inline std::string success_matrix_svg(const RunReport& r) {
  svg::HeatmapOptions o;
  o.title = (r.name().empty() ? std::string("Success matrix") : r.name() + ": success matrix");
  return svg::success_matrix_heatmap(r.success, r.task_names, o);
}

inline std::string stage_average_svg(const RunReport& r) {
  svg::Series s;
  s.name = r.name();
  for (int k = 0; k < r.success.completed_stages(); ++k) {
    s.y.push_back(r.success.stage_average(k));
    s.y_std.push_back(r.success.stage_average_std(k));
  }
  return svg::stage_average_chart({s}, r.name() + ": average success over seen tasks");
}

// Without reference curves one chart of every stage's curve; with them one panel per task
// (three per row) comparing the stage's curve with the single-task reference (the paper's Fig. 4).
inline std::string learning_curves_svg(const RunReport& r) {
  const std::string x_label = "Environment steps in the stage";
  const auto stage_series = [&](std::size_t k, const std::string& name) {
    const StageRecord& s = r.stages[k];
    svg::Series series{name, s.curve.steps, s.curve.success, {}, int(k), false};
    if (s.handed_over_at >= 0) {
      series.ring_x = double(s.handed_over_at);
      series.name += " (ringed: handed over)";
    }
    return series;
  };
  if (r.reference_curves.empty()) {
    std::vector<svg::Series> series;
    for (std::size_t k = 0; k < r.stages.size(); ++k) series.push_back(stage_series(k, "Stage " + std::to_string(k + 1) + ": " + r.task_names[k]));
    return svg::learning_curves_chart(series, r.name() + ": learning curves", x_label);
  }
  std::vector<std::string> panels;
  for (std::size_t k = 0; k < r.stages.size(); ++k) {
    const LearningCurve& ref = r.reference_curves[k];
    svg::ChartOptions o;
    o.title = "Stage " + std::to_string(k + 1) + ": " + r.task_names[k];
    o.x_label = x_label;
    o.width = 440;
    o.height = 330;
    o.legend_below = true;
    panels.push_back(svg::line_chart({stage_series(k, r.name()), {"Single-task (from scratch)", ref.steps, ref.success, {}, 6, true}}, o));
  }
  return svg::arrange(panels, 3, r.name() + ": learning curves against single-task references");
}

// Each task's retention: its success after the stage that learned it and after every later one
// (left), and, for methods that distil from a frozen teacher, the drift on its archive at the end of
// every later stage, KL(policy || teacher) in nats (right).
inline std::string retention_svg(const RunReport& r) {
  const int done = r.success.completed_stages();
  std::vector<svg::Series> success, drift;
  double kl_max = 0;
  for (int i = 0; i < done; ++i) {
    svg::Series s{r.task_names[std::size_t(i)], {}, {}, {}, i, false};
    svg::Series d = s;
    for (int k = i; k < done; ++k) {
      s.x.push_back(k + 1);
      s.y.push_back(r.success.mean(i, k));
      const std::vector<double>& kl = r.stages[std::size_t(k)].teacher_kl;
      if (k > i && std::size_t(i) < kl.size()) {
        d.x.push_back(k + 1);
        d.y.push_back(kl[std::size_t(i)]);
        if (std::isfinite(kl[std::size_t(i)])) kl_max = std::max(kl_max, kl[std::size_t(i)]);
      }
    }
    success.push_back(s);
    if (!d.x.empty()) drift.push_back(d);
  }
  svg::ChartOptions o;
  o.title = "Success after each stage";
  o.x_label = "After stage";
  o.integer_x = true;
  o.legend_below = true;
  o.width = 520;
  const std::string left = svg::line_chart(success, o);
  const std::string title = r.name() + ": what each task keeps";
  if (drift.empty()) return svg::arrange({left}, 1, title);
  o.title = "Drift on each task archive";
  o.y_label = "KL(policy || teacher), nats";
  o.y_percent = false;
  o.y_max = kl_max > 0 ? std::ceil(kl_max * 10 * 1.05) / 10 : 1;
  return svg::side_by_side({left, svg::line_chart(drift, o)}, title);
}

// Writes dir/report.json and its pictures dir/success_matrix.svg, dir/stage_average.svg,
// dir/learning_curves.svg and dir/retention.svg (each atomically); creates dir if needed.
inline void write_report(const RunReport& r, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  svg::write_svg_file(dir / "success_matrix.svg", success_matrix_svg(r));
  svg::write_svg_file(dir / "stage_average.svg", stage_average_svg(r));
  svg::write_svg_file(dir / "learning_curves.svg", learning_curves_svg(r));
  svg::write_svg_file(dir / "retention.svg", retention_svg(r));
  write_report_json(r, dir);
}

namespace detail {

// A summary table's number, NaN where it holds null (not measured).
inline double number_or_nan(const json& v) { return v.is_number() ? v.get<double>() : std::nan(""); }

inline std::string pct(double rate) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(1);
  s << rate * 100;
  return s.str();
}

inline std::string pm(const MeanStd& m) { return std::isnan(m.mean) ? "–" : pct(m.mean) + " ± " + pct(m.std); }

// `text` safe inside a Markdown table cell.
inline std::string md_cell(const std::string& text) {
  std::string out;
  for (char c : text) out += c == '|' ? std::string("\\|") : std::string(1, c == '\n' ? ' ' : c);
  return out;
}

// A_k of one method of a summary table, for every stage (unfinished stages: not measured).
inline std::vector<MeanStd> stage_averages(const json& method, int stages) {
  std::vector<MeanStd> a(static_cast<std::size_t>(stages));
  const json& sa = method.at("stage_average");
  for (std::size_t k = 0; k < sa.at("mean").size() && k < a.size(); ++k) a[k] = {number_or_nan(sa["mean"][k]), number_or_nan(sa["std"][k])};
  return a;
}

inline MeanStd matrix_entry(const json& method, std::size_t i, std::size_t k) {
  const json& m = method.at("success_matrix");
  return {number_or_nan(m.at("mean").at(i).at(k)), number_or_nan(m.at("std").at(i).at(k))};
}

}  // namespace detail

// A summary table (summarize()) as Markdown: A_k per method, then each method's S[i][k].
inline std::string summary_markdown(const json& table) {
  const std::vector<std::string> tasks = table.at("tasks").get<std::vector<std::string>>();
  const int T = int(tasks.size());
  std::ostringstream md, md_matrices;
  md << "| Method | Runs | ± over |";
  for (int k = 0; k < T; ++k) md << " Stage " << k + 1 << " |";
  md << " Final A_T (" << int(std::lround(table.value("ci_level", 0.95) * 100)) << "% CI) |\n|---|---|---|";
  for (int k = 0; k <= T; ++k) md << "---|";
  md << "\n";
  for (const json& m : table.at("methods")) {
    const std::string method = m.at("method").get<std::string>();
    const bool over_seeds = m.at("spread").get<std::string>() == "seeds";
    const std::vector<detail::MeanStd> a = detail::stage_averages(m, T);
    std::string final_md = "–";
    if (m.at("final_average").is_object()) {
      const json& f = m["final_average"];
      final_md = detail::pm({detail::number_or_nan(f.at("mean")), detail::number_or_nan(f.at("std"))}) + " [" +
                 detail::pct(f.at("ci").at("lower").get<double>()) + ", " + detail::pct(f.at("ci").at("upper").get<double>()) + "]";
    }
    md << "| " << detail::md_cell(method) << " | " << m.at("runs").get<int>() << " | " << (over_seeds ? "seeds" : "eval sets") << " |";
    for (int k = 0; k < T; ++k) md << " " << detail::pm(a[std::size_t(k)]) << " |";
    md << " " << final_md << " |\n";

    md_matrices << "\n### " << detail::md_cell(method) << ": S[i][k] (%), mean ± std over " << (over_seeds ? "seeds" : "evaluation sets")
                << "\n\n| Task |";
    for (int k = 0; k < T; ++k) md_matrices << " Stage " << k + 1 << " |";
    md_matrices << "\n|---|";
    for (int k = 0; k < T; ++k) md_matrices << "---|";
    md_matrices << "\n";
    for (int i = 0; i < T; ++i) {
      md_matrices << "| " << detail::md_cell(tasks[std::size_t(i)]) << " |";
      for (int k = 0; k < T; ++k)
        md_matrices << " " << (i > k ? std::string("") : detail::pm(detail::matrix_entry(m, std::size_t(i), std::size_t(k)))) << " |";
      md_matrices << "\n";
    }
    md_matrices << "| **A_k** |";
    for (int k = 0; k < T; ++k) md_matrices << " " << detail::pm(a[std::size_t(k)]) << " |";
    md_matrices << "\n";
  }
  return "## Average success over seen tasks A_k (%), mean ± std\n\n" + md.str() + md_matrices.str();
}

// A summary table's figure: final success per task and A_T per method (bars), A_k per method (lines).
inline std::string summary_svg(const json& table) {
  std::vector<std::string> groups = table.at("tasks").get<std::vector<std::string>>();
  const int T = int(groups.size());
  std::vector<svg::Series> curves;
  std::vector<svg::BarSeries> bars;
  for (const json& m : table.at("methods")) {
    const std::string method = m.at("method").get<std::string>();
    const int done = m.at("completed_stages").get<int>();
    const std::vector<detail::MeanStd> a = detail::stage_averages(m, T);
    svg::Series line{method, {}, {}, {}, -1, false};
    for (int k = 0; k < done; ++k) {
      line.x.push_back(k + 1);
      line.y.push_back(a[std::size_t(k)].mean);
      line.y_std.push_back(a[std::size_t(k)].std);
    }
    curves.push_back(line);
    svg::BarSeries bar{method, {}, {}};
    for (int i = 0; i < T; ++i) {
      const detail::MeanStd v = detail::matrix_entry(m, std::size_t(i), std::size_t(T - 1));
      bar.mean.push_back(v.mean);
      bar.std.push_back(v.std);
    }
    bar.mean.push_back(a[std::size_t(T - 1)].mean);
    bar.std.push_back(a[std::size_t(T - 1)].std);
    bars.push_back(bar);
  }
  groups.push_back("Final average A_T");
  svg::ChartOptions bar_options;
  bar_options.title = "Success after the last stage";
  bar_options.x_label = "Task";
  return svg::side_by_side({svg::grouped_bar_chart(groups, bars, bar_options), svg::stage_average_chart(curves)},
                           "Methods compared (mean ± std)");
}

// Writes dir/summary.json, dir/summary.md and dir/summary.svg (each atomically).
inline void write_summary(const json& table, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  svg::write_svg_file(dir / "summary.svg", summary_svg(table));
  cider::detail::write_file_atomic(dir / "summary.md", {summary_markdown(table)});
  write_json_file(dir / "summary.json", table);
}

}  // namespace cider
