// cider.Continual: the CIDER stage loop (cider/algo/interactive_distillation.hpp) over envs made
// by cider.bullet.make / cider.point_reach.make, with the driver's JSON config as a dict; its
// report as a dict, its success matrix as a numpy array, and report.json with the pictures.

#include "continual_handle.hpp"
#include "convert.hpp"

#include "cider/algo/continual_config_json.hpp"
#include "cider/algo/continual_report.hpp"
#include "cider/tools/report_figures.hpp"

#include <pybind11/functional.h>
#include <pybind11/stl.h>

#include <iostream>

namespace cider_python {
namespace {

// Progress lines to stderr (when verbose), and Ctrl-C: a pending KeyboardInterrupt ends the run
// at the next progress point (the run directory resumes after the last completed stage).
class PythonProgress : public cider::ProgressSink {
 public:
  explicit PythonProgress(bool verbose) : stream_(std::cerr), verbose_(verbose) {}
  void point(const cider::ProgressPoint& p) override {
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (verbose_) stream_.point(p);
  }
  void note(const std::string& source, const std::string& text) override {
    if (verbose_) stream_.note(source, text);
  }
  void run_started(std::size_t completed) override {
    if (verbose_) stream_.run_started(completed);
  }
  void stage(const cider::ProgressStage& s) override {
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (verbose_) stream_.stage(s);
  }

 private:
  cider::StreamProgress stream_;
  bool verbose_;
};

// The suites' settings the driver applies before its --config (target entropy, BC weight, the
// preset: presets.hpp), from the first task's suite, with the dict's fields over them. An "operator" section (the driver
// config's) must match the tasks' own operator rules, which cider.bullet.make sets.
cider::ContinualConfig continual_config(const std::vector<EnvHandle>& envs, const std::string& preset, const py::handle& config,
                                        cider::json& operator_settings) {
  if (envs.empty()) throw std::invalid_argument("Continual: tasks is empty, expected a list of envs (cider.bullet.make, cider.point_reach.make)");
  const SuiteInfo& info = envs.front().suite_info();
  operator_settings = info.operator_settings;
  cider::json j = to_json(config, "config");
  if (j.contains("operator")) {
    if (j["operator"] != operator_settings)
      throw std::invalid_argument("config.operator: the tasks' operator rules are " + operator_settings.dump() +
                                  "; give other rules to cider.bullet.make(..., operator_rules=...)");
    j.erase("operator");
  }
  cider::ContinualConfig base;
  base.rlpd.target_entropy = info.target_entropy;
  base.rlpd.bc_weight = info.bc_weight;
  base = config_errors_as_value_errors([&] { return with_preset(base, info.presets(preset)); });
  return config_errors_as_value_errors([&] { return cider::continual_config_from_json(j, base); });
}

py::dict stage_dict(const cider::StageResult& r) {
  return py::dict(py::arg("task") = r.task, py::arg("training") = from_json(cider::to_json(r.training)), py::arg("eval_sets") = r.eval_sets,
                  py::arg("distill_updates") = r.distill_updates, py::arg("last_distill_loss") = r.last_distill_loss,
                  py::arg("teacher_kl") = r.teacher_kl, py::arg("wall_seconds") = r.wall_seconds);
}

}  // namespace

ContinualHandle::ContinualHandle(std::vector<EnvHandle> envs, const std::string& preset, const py::handle& config, std::uint64_t seed,
                                 const std::string& run_dir, std::string method, bool verbose)
    : envs_(std::move(envs)), seed_(seed), method_(std::move(method)) {
  config_ = continual_config(envs_, preset, config, operator_settings_);
  std::vector<cider::ContinualTask> tasks;
  for (const EnvHandle& e : envs_) tasks.push_back(e.task());
  progress_ = std::make_unique<PythonProgress>(verbose);
  loop_ = std::make_unique<cider::InteractiveDistillation<float>>(tasks, config_, seed, run_dir, progress_.get());
  cider::StageHooks<float> hooks;
  hooks.before_stage = [this](cider::InteractiveDistillation<float>&, std::size_t k) {
    if (before_stage) before_stage(k);
  };
  hooks.after_training = [this](cider::InteractiveDistillation<float>&, std::size_t k, cider::OnlineTrainer<float>&) {
    if (after_training) after_training(k);
  };
  loop_->set_hooks(std::move(hooks));
}
ContinualHandle::~ContinualHandle() = default;

cider::json ContinualHandle::config_json() const {
  cider::json j = cider::to_json(config_);
  if (!operator_settings_.is_null()) j["operator"] = operator_settings_;
  return j;
}

cider::RunReport ContinualHandle::report() const {
  std::vector<std::string> names;
  for (const cider::ContinualTask& t : loop_->tasks()) names.push_back(t.name);
  return cider::make_run_report(method_, config_json(), seed_, names, loop_->results(), config_.eval_sets, config_.eval_episodes,
                                double(config_.trainer.max_env_steps));
}

void bind_continual(py::module_& m) {
  py::class_<ContinualHandle>(m, "Continual",
                              "The continual stage loop (CIDER by default) over `tasks`, in that order. config: a dict with the "
                              "driver's --config fields (rlpd, trainer, archive, distill, distill_ratio, ...; `cider_continual run "
                              "--print-config` prints them all) over the paper's defaults with the suite's target entropy and BC "
                              "weight and the driver's preset ('paper' or 'quick', as --preset). After every stage the learner, archives and progress are saved under run_dir; a new "
                              "Continual on the same run_dir and seed resumes after the last completed stage.")
      .def(py::init([](const std::vector<EnvHandle>& tasks, const std::string& preset, const py::object& config, std::uint64_t seed,
                       const std::string& run_dir, const std::string& method, bool verbose) {
             return std::make_unique<ContinualHandle>(tasks, preset, config, seed, run_dir, method, verbose);
           }),
           py::arg("tasks"), py::kw_only(), py::arg("preset") = "paper", py::arg("config") = py::none(), py::arg("seed") = 1,
           py::arg("run_dir"), py::arg("method") = "cider", py::arg("verbose") = false)
      .def("run",
           [](ContinualHandle& h) {
             py::list stages;
             for (const cider::StageResult& r : h.loop().run()) stages.append(stage_dict(r));
             return stages;
           },
           "Runs (or resumes) every stage; returns one dict per stage. Ctrl-C stops at the next progress point.")
      .def("distill_update", [](ContinualHandle& h) { return h.loop().distill_update(); },
           "One update of the retention objective (in a before_stage callback of a stage k > 0); returns its loss.")
      .def("evaluate_task", [](ContinualHandle& h, std::size_t i) {
             if (i >= h.loop().tasks().size()) throw py::index_error("evaluate_task: no task " + std::to_string(i));
             return h.loop().evaluate_task(i);
           }, py::arg("task"), "The current policy's deterministic success rate on task `task`, one value per evaluation set.")
      .def_property_readonly("learner", [](ContinualHandle& h) {
             cider::InteractiveDistillation<float>* loop = &h.loop();
             return LearnerHandle([loop]() -> cider::Rlpd<float>& { return loop->learner(); });
           }, py::keep_alive<0, 1>(), "The loop's learner (act, parameters, parameter_hash, save).")
      .def_property_readonly("completed_stages", [](ContinualHandle& h) { return h.loop().results().size(); })
      .def_property_readonly("stages", [](ContinualHandle& h) {
        py::list stages;
        for (const cider::StageResult& r : h.loop().results()) stages.append(stage_dict(r));
        return stages;
      })
      .def_property_readonly("config", [](const ContinualHandle& h) { return from_json(h.config_json()); }, "The full configuration.")
      .def("report", [](const ContinualHandle& h) { return from_json(cider::to_json(h.report())); },
           "The run's report as a dict (the form of report.json).")
      .def("success_matrix",
           [](const ContinualHandle& h) {
             const cider::RunReport r = h.report();
             const int n = r.success.num_tasks();
             py::array_t<double> s({n, n});
             auto v = s.mutable_unchecked<2>();
             for (int i = 0; i < n; ++i)
               for (int k = 0; k < n; ++k) v(i, k) = r.success.has(i, k) ? r.success.mean(i, k) : std::nan("");
             return s;
           },
           "S[task i, stage k]: the mean success rate of the stage-k policy on task i (NaN: not measured).")
      .def("write_report",
           [](const ContinualHandle& h, const std::string& dir, const std::string& label) {
             cider::RunReport r = h.report();
             r.label = label;
             cider::write_report(r, dir);
           },
           py::arg("dir"), py::arg("label") = "",
           "Writes report.json and the pictures (success_matrix.svg, stage_average.svg, learning_curves.svg, retention.svg).")
      .def_readwrite("before_stage", &ContinualHandle::before_stage,
                     "None or a callable(stage) run at the start of each stage, after the learner is set up.")
      .def_readwrite("after_training", &ContinualHandle::after_training,
                     "None or a callable(stage) run after each stage's training, before its archive and evaluation.")
      .def("archives", [](const ContinualHandle& h) { return archive_snapshots(h.loop().archives()); },
           "Copies of the finished tasks' archives (cider.Archive).")
      .def("teacher_cache", [](const ContinualHandle& h) { return teacher_cache_snapshot(h.loop()); },
           "During a distillation stage: {'teacher_hash': str, 'tasks': [{'mean', 'log_std'}: float32 (N, action_dim)]}; else None.");
}

}  // namespace cider_python
