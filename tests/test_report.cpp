#include <doctest/doctest.h>

#include "cider/eval/report.hpp"
#include "cider/tools/report_figures.hpp"
#include "test_util.hpp"

#include <fstream>
#include <sstream>

using namespace cider;
using namespace cider::test;

namespace {

const std::vector<std::string> kTasks = {"Socket Insertion", "Toothbrush Hanging", "Phone-Box Closing"};

// A 3-task run: S[i][k] from per-set success counts (5 x 20), learning curves, references.
RunReport make_run(const std::string& method, std::uint64_t seed, int drop) {
  RunReport r;
  r.method = method;
  r.seeds = {seed};
  r.config = {{"ratio", 1}, {"routing", "default"}, {"nested", {{"lr", 3e-4}}}};
  r.task_names = kTasks;
  r.success = SuccessMatrix(3);
  for (int k = 0; k < 3; ++k)
    for (int i = 0; i <= k; ++i) {
      const int base = 20 - drop * (k - i);
      r.success.set_counts(i, k, {base, base, base - (i == 0 && base > 0 ? 1 : 0), base, base});
    }
  for (int k = 0; k < 3; ++k) {
    StageRecord s;
    s.curve = {{0, 500, 1000, 1500}, {0.0, 0.3, 0.8, 1.0}};
    s.step_budget = 2000;
    s.wall_time_s = 60.5 + k;
    s.env_steps = 1500;
    s.interventions = 40 - 10 * k;
    s.eval_episodes = 4 * 20 + 100 * (k + 1);
    for (int i = 0; i < k; ++i) s.teacher_kl.push_back(0.01 * (i + 1));
    r.stages.push_back(s);
    r.reference_curves.push_back({{0, 1000, 2000}, {0.0, 0.5, 1.0}});
  }
  return r;
}

bool well_formed(const fs::path& file) {
  const std::string command =
      "/usr/bin/python3 -c \"import xml.dom.minidom,sys; xml.dom.minidom.parse(sys.argv[1])\" '" + file.string() + "'";
  return std::system(command.c_str()) == 0;
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void check_well_formed(const TempDir& dir, const std::string& name, const std::string& svg) {
  const fs::path file = dir / name;
  svg::write_svg_file(file, svg);
  CHECK_MESSAGE(well_formed(file), name << " is not well-formed XML (needs /usr/bin/python3)");
}

}  // namespace

TEST_CASE("svg: text is escaped for XML") {
  CHECK(svg::escape("a<b & \"c\" 'd'>") == "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;");
  CHECK(svg::escape(std::string("x\x01y")) == "xy");
  CHECK(svg::escape("\xC2\xB1") == "\xC2\xB1");
  CHECK(svg::escape("\xFF") == "\xEF\xBF\xBD");
  CHECK(svg::percent_label(0.93) == "93%");
  CHECK(svg::percent_label(0.558) == "55.8%");
  CHECK(svg::percent_label(1.0) == "100%");
}

TEST_CASE("svg: labels wrap at spaces, and long names after an underscore or hyphen") {
  using V = std::vector<std::string>;
  CHECK(svg::detail::wrap("socket_insertion", 11) == V{"socket_", "insertion"});
  CHECK(svg::detail::wrap("chip_tray_placement", 11) == V{"chip_tray_", "placement"});
  CHECK(svg::detail::wrap("cider:routing=frozen", 8) == V{"cider:ro", "uting=fr", "ozen"});  // no joint: cut
  CHECK(svg::detail::wrap("final success per task", 10) == V{"final", "success", "per task"});
  CHECK(svg::detail::wrap("a b c d e f g h", 1, 3) == V{"a", "b", "c\xE2\x80\xA6"});
}

TEST_CASE("svg: heatmap, charts and bars are well-formed and hold the expected text") {
  TempDir dir("svg-");
  const SuccessMatrix s = SuccessMatrix::from_rates({{1.0, 0.6, 0.45}, {std::nan(""), 0.9, 0.7}, {std::nan(""), std::nan(""), 0.8}});
  const std::vector<std::string> names = {"Socket <Insertion>", "Tooth & brush", "Phone-Box Closing"};
  const std::string heat = svg::success_matrix_heatmap(s, names);
  check_well_formed(dir, "heat.svg", heat);
  for (const char* cell : {">100%<", ">60%<", ">45%<", ">90%<", ">70%<", ">80%<", ">75%<", ">65%<"})  // S entries and A_k
    CHECK_MESSAGE(contains(heat, cell), cell);
  CHECK(contains(heat, ">&lt;Insertion&gt;<"));  // wrapped: one word per line here
  CHECK(contains(heat, ">Tooth &amp;<"));
  CHECK(contains(heat, "Stage 3"));
  CHECK(contains(heat, "linearGradient"));
  CHECK_FALSE(contains(heat, "\xC2\xB1"));  // one set per entry: no std line

  svg::Series a{"CIDER", {}, {1.0, 0.95, 0.9}, {0.0, 0.02, 0.01}};
  svg::Series b{"Finetune", {}, {1.0, 0.5, std::nan("")}, {}};
  const std::string stage = svg::stage_average_chart({a, b});
  check_well_formed(dir, "stage.svg", stage);
  CHECK(contains(stage, ">CIDER<"));
  CHECK(contains(stage, ">Finetune<"));
  CHECK(contains(stage, ">100%<"));

  const std::string curves = svg::learning_curves_chart({{"Stage 1", {0, 5000, 12000}, {0, 0.5, 1}, {}}});
  check_well_formed(dir, "curves.svg", curves);
  CHECK(contains(curves, ">10k<"));
  CHECK(contains(curves, "Environment steps"));

  svg::ChartOptions o;
  o.title = "Final success";
  const std::string bars = svg::grouped_bar_chart({"Task A", "Task B"}, {{"CIDER", {1.0, 0.9}, {0.0, 0.05}}, {"EWC", {0.2, 0.9}, {}}}, o);
  check_well_formed(dir, "bars.svg", bars);
  CHECK(contains(bars, ">Task B<"));
  CHECK(contains(bars, ">EWC<"));

  const std::string both = svg::side_by_side({bars, stage}, "Both");
  check_well_formed(dir, "both.svg", both);
  CHECK(contains(both, ">Both<"));

  CHECK(contains(error_of<std::invalid_argument>([&] { svg::success_matrix_heatmap(s, {"one"}); }), "task_names has 1 names for 3 tasks"));
  CHECK(contains(error_of<std::invalid_argument>([&] { svg::line_chart({{"x", {1, 2}, {0.5}, {}}}, {}); }), "x and y differ"));
  CHECK(contains(error_of<std::invalid_argument>([&] { svg::grouped_bar_chart({"A"}, {{"m", {0.1, 0.2}, {}}}, o); }), "2 means for 1 groups"));
}

TEST_CASE("run report: JSON round trip and derived metrics") {
  const RunReport r = make_run("CIDER", 3, 2);
  const json j = to_json(r);
  CHECK(j.at("schema") == "cider.run_report");
  CHECK(j.at("library_version") == CIDER_VERSION_STRING);
  CHECK(j.at("tasks") == json(kTasks));
  CHECK(j.at("evaluation").at("sets") == 5);
  CHECK(j.at("success_matrix").at("sets")[1][0].is_null());
  CHECK(j.at("success_matrix").at("sets")[0][2].size() == 5);
  // S[0][2] = 16/20 except one set at 15/20; S[1][2] = 18/20; S[2][2] = 1.
  CHECK(j.at("success_matrix").at("mean")[0][2].get<double>() == doctest::Approx(0.79));
  CHECK(j.at("stage_average").size() == 3);
  CHECK(j.at("final_average").get<double>() == doctest::Approx((0.79 + 0.9 + 1.0) / 3));
  CHECK(j.at("forgetting")[0].get<double>() == doctest::Approx(0.99 - 0.79));
  CHECK(j.at("forgetting")[1].get<double>() == doctest::Approx(0.1));
  CHECK(j.at("libero").at("fwt_from") == "learning_curves");
  // curve 0, .3, .8, 1 (already increasing) -> FWT_k = 2.1 / 4.
  CHECK(j.at("libero").at("fwt").get<double>() == doctest::Approx(0.525));
  // AUC over the 2000-step budget: 0.5*(0+.3)*500 + 0.5*(.3+.8)*500 + 0.5*(.8+1)*500 + 1*500 = 1300 -> 0.65
  // against the reference's 0.5: FT = (0.65 - 0.5) / 0.5.
  CHECK(j.at("forward_transfer")[0].get<double>() == doctest::Approx(0.3));
  CHECK(j.at("mean_forward_transfer").get<double>() == doctest::Approx(0.3));
  CHECK(contains(j.at("build").at("compiler").get<std::string>(), "."));
  CHECK(j.at("totals").at("env_steps") == 4500);
  CHECK(j.at("totals").at("interventions") == 40 + 30 + 20);
  CHECK(j.at("totals").at("evaluation_episodes") == 3 * 80 + 100 + 200 + 300);
  CHECK(j.at("stages")[2].at("wall_time_s").get<double>() == doctest::Approx(62.5));
  CHECK(j.at("final_average_ci").at("lower").get<double>() <= j.at("final_average").get<double>());

  const RunReport back = run_report_from_json(j);
  CHECK(back.method == "CIDER");
  CHECK(back.seeds == std::vector<std::uint64_t>{3});
  CHECK(back.config == r.config);
  CHECK(back.success.sets(0, 2) == r.success.sets(0, 2));
  CHECK(back.stages[1].interventions == 30);
  CHECK(j.at("stages")[0].count("teacher_kl") == 0);  // nothing distilled into the first stage
  CHECK(back.stages[2].teacher_kl == std::vector<double>{0.01, 0.02});
  CHECK(back.reference_curves.size() == 3);
  CHECK(to_json(back) == j);
  CHECK(j.at("stages")[1].count("handed_over_at") == 0);  // each stage kept its last parameters

  RunReport restored = make_run("CIDER", 3, 2);
  restored.stages[1].handed_over_at = 1000;
  const json rj = to_json(restored);
  CHECK(rj.at("stages")[1].at("handed_over_at") == 1000);
  CHECK(run_report_from_json(rj).stages[1].handed_over_at == 1000);
  CHECK(run_report_from_json(rj).stages[2].handed_over_at == -1);

  // A run in progress: two of three stages, no final average yet.
  RunReport partial = make_run("CIDER", 3, 2);
  partial.success = SuccessMatrix(3);
  partial.success.set_counts(0, 0, {20, 20, 20, 20, 20});
  partial.success.set_counts(0, 1, {10, 10, 10, 10, 10});
  partial.success.set_counts(1, 1, {20, 20, 20, 20, 20});
  partial.stages.resize(2);
  const json pj = to_json(partial);
  CHECK(pj.at("completed_stages") == 2);
  CHECK(pj.at("final_average").is_null());
  CHECK(pj.at("libero").is_null());
  CHECK(pj.at("forgetting")[0].get<double>() == doctest::Approx(0.5));
  CHECK(to_json(run_report_from_json(pj)) == pj);
}

TEST_CASE("run report: write_report writes report.json and four pictures") {
  TempDir dir("report-");
  const RunReport r = make_run("CIDER", 3, 2);
  write_report(r, dir.path / "run");
  const std::set<std::string> expected = {"report.json", "success_matrix.svg", "stage_average.svg", "learning_curves.svg", "retention.svg"};
  std::set<std::string> found;
  for (const auto& e : fs::directory_iterator(dir.path / "run")) found.insert(e.path().filename().string());
  CHECK(found == expected);  // no temporaries left behind
  for (const char* svg_name : {"success_matrix.svg", "stage_average.svg", "learning_curves.svg", "retention.svg"})
    CHECK_MESSAGE(well_formed(dir.path / "run" / svg_name), svg_name);
  const std::string heat = read_text(dir.path / "run" / "success_matrix.svg");
  CHECK(contains(heat, ">79%<"));
  CHECK(contains(heat, ">90%<"));
  CHECK(contains(heat, "\xC2\xB1" "2.2"));  // std over sets of S[0][2]: sqrt(0.002 / 4) ≈ 0.022
  const std::string curves = read_text(dir.path / "run" / "learning_curves.svg");
  CHECK(contains(curves, ">Stage 3: Phone-Box Closing<"));  // one panel per task against its reference
  CHECK(contains(curves, ">Single-task (from scratch)<"));
  const RunReport back = read_report(dir.path / "run");
  CHECK(to_json(back) == to_json(r));
  CHECK_FALSE(contains(curves, "handed over"));

  // A stage that handed over an earlier evaluation's parameters rings that point of its curve.
  RunReport restored = make_run("CIDER", 3, 2);
  restored.stages[1].handed_over_at = 1000;
  const std::string ringed = learning_curves_svg(restored);
  CHECK(contains(ringed, "(ringed: handed over)"));
  CHECK(contains(ringed, "r=\"7\" fill=\"none\""));
  restored.reference_curves.clear();  // one chart of all stages
  CHECK(contains(learning_curves_svg(restored), ">Stage 2: Toothbrush Hanging (ringed: handed over)<"));
}

TEST_CASE("run report: the retention picture draws each task after every later stage, and its drift") {
  const RunReport r = make_run("CIDER", 1, 2);
  const std::string with_drift = retention_svg(r);
  CHECK(contains(with_drift, ">Success after each stage<"));
  CHECK(contains(with_drift, ">Drift on each task archive<"));
  CHECK(contains(with_drift, "KL(policy || teacher), nats"));
  for (const std::string& task : kTasks) CHECK(contains(with_drift, task));
  // Success: one line per task (the last task's is one point, drawn as a marker in a polyline of
  // one point); drift: one line per earlier task (tasks 1 and 2 of 3), 0.01-0.02 nats, so the axis
  // tops out at 0.1 and is labelled in nats, not percent.
  std::size_t lines = 0;
  for (std::size_t at = with_drift.find("<polyline"); at != std::string::npos; at = with_drift.find("<polyline", at + 1)) ++lines;
  CHECK(lines == 3 + 2);
  CHECK(contains(with_drift, ">0.1<"));
  RunReport finetune = make_run("Finetune", 1, 5);
  for (StageRecord& s : finetune.stages) s.teacher_kl.clear();
  const std::string without = retention_svg(finetune);
  CHECK(contains(without, ">Success after each stage<"));
  CHECK_FALSE(contains(without, "Drift"));
}

TEST_CASE("run report: bad input names the field") {
  json j = to_json(make_run("CIDER", 1, 2));
  auto error = [](const json& bad) { return error_of<std::runtime_error>([&] { run_report_from_json(bad, "r.json"); }); };
  json bad = j;
  bad["schema"] = "other";
  CHECK(contains(error(bad), "r.json: field 'schema'"));
  bad = j;
  bad.erase("tasks");
  CHECK(contains(error(bad), "missing field 'tasks'"));
  bad = j;
  bad["success_matrix"]["sets"][0][1][2] = 1.5;
  CHECK(contains(error(bad), "success_matrix.sets[0][1]"));
  CHECK(contains(error(bad), "outside [0, 1]"));
  bad = j;
  bad["success_matrix"]["sets"][2][0] = json::array({1, 1, 1, 1, 1});
  CHECK(contains(error(bad), "task 2 is not seen at stage 0"));
  bad = j;
  bad["stages"][0]["env_steps"] = -1;
  CHECK(contains(error(bad), "env_steps"));
  bad = j;
  bad["stages"][1]["learning_curve"]["env_steps"] = json::array({0, 0, 1, 2});
  CHECK(contains(error(bad), "stages[1].curve.steps[1] is not greater"));

  RunReport r = make_run("CIDER", 1, 2);
  r.task_names.pop_back();
  CHECK(contains(error_of<std::invalid_argument>([&] { to_json(r); }), "success has 3 tasks but task_names has 2"));
  r = make_run("CIDER", 1, 2);
  r.stages[2].step_budget = 1000;
  CHECK(contains(error_of<std::invalid_argument>([&] { to_json(r); }), "stages[2].curve: last step 1500"));
}

TEST_CASE("summary: methods x seeds as a JSON table, Markdown and a figure") {
  // CIDER: two seeds with identical results; Finetune: one seed (spread over evaluation sets).
  const std::vector<RunReport> runs = {make_run("CIDER", 1, 0), make_run("Finetune", 1, 10), make_run("CIDER", 2, 0)};
  const json table = summarize(runs);
  const std::string md = summary_markdown(table);
  const json& methods = table.at("methods");
  REQUIRE(methods.size() == 2);
  CHECK(methods[0].at("method") == "CIDER");
  CHECK(methods[0].at("runs") == 2);
  CHECK(methods[0].at("spread") == "seeds");
  CHECK(methods[0].at("seeds") == json::array({1, 2}));
  CHECK(methods[1].at("spread") == "evaluation_sets");
  // Finetune: S[0][1] = 10/20 except 9/20 in one set, S[1][1] = 1 -> A_1 = (0.49 + 1) / 2.
  CHECK(methods[1].at("stage_average").at("mean")[1].get<double>() == doctest::Approx(0.745));
  // CIDER's two seeds agree, so the std over seeds is 0 even though its sets differ.
  CHECK(methods[0].at("stage_average").at("std")[2].get<double>() == doctest::Approx(0.0));
  CHECK(methods[0].at("final_average").at("ci").at("lower").get<double>() == doctest::Approx(methods[0].at("final_average").at("mean").get<double>()));
  CHECK(methods[1].at("success_matrix").at("mean")[1][0].is_null());

  CHECK(contains(md, "| Method | Runs | ± over | Stage 1 | Stage 2 | Stage 3 | Final A_T (95% CI) |"));
  CHECK(contains(md, "| CIDER | 2 | seeds | 99.0 ± 0.0 |"));  // A_0 = S[0][0] = 0.99 in both seeds
  CHECK(contains(md, "| Finetune | 1 | eval sets | 99.0 ± 2.2 | 74.5 ± 1.1 |"));
  CHECK(contains(md, "### Finetune: S[i][k] (%), mean ± std over evaluation sets"));
  CHECK(contains(md, "| Toothbrush Hanging |  | 100.0 ± 0.0 | 50.0 ± 0.0 |"));

  TempDir dir("summary-");
  write_summary(table, dir.path);
  CHECK(dir.entries() == std::set<std::string>{"summary.json", "summary.md", "summary.svg"});
  CHECK(well_formed(dir / "summary.svg"));
  const std::string fig = read_text(dir / "summary.svg");
  CHECK(contains(fig, ">Final average A_T<"));
  CHECK(contains(fig, ">Finetune<"));
  CHECK(read_json_file(dir / "summary.json") == table);
  CHECK(read_text(dir / "summary.md") == md);

  RunReport other = make_run("EWC", 1, 0);
  other.task_names[2] = "Something else";
  CHECK(contains(error_of<std::invalid_argument>([&] { summarize({runs[0], other}); }), "runs[1] (EWC) has a different task sequence"));
  CHECK(contains(error_of<std::invalid_argument>([&] { summarize({}); }), "runs is empty"));
}

TEST_CASE("summary: a label names a run apart from its method (ablations)") {
  RunReport ablation = make_run("CIDER", 1, 10);
  ablation.label = "CIDER, routing both";
  TempDir dir("label-");
  write_report(ablation, dir.path);
  const RunReport back = read_report(dir / "report.json");
  CHECK(back.method == "CIDER");
  CHECK(back.label == "CIDER, routing both");
  CHECK(contains(read_text(dir / "success_matrix.svg"), "CIDER, routing both: success matrix"));

  const json table = summarize({make_run("CIDER", 1, 0), back, make_run("CIDER", 2, 0)});
  const json& methods = table.at("methods");
  REQUIRE(methods.size() == 2);  // the labelled run is not averaged into the unlabelled CIDER runs
  CHECK(methods[0].at("method") == "CIDER");
  CHECK(methods[0].at("runs") == 2);
  CHECK(methods[1].at("method") == "CIDER, routing both");
  CHECK(methods[1].at("runs") == 1);
}
