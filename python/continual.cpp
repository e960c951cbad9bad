// cider.Continual: the continual stage loop (cider/continual/continual_loop.hpp) running one of the
// driver's online methods (CIDER by default) over envs made by cider.bullet.make /
// cider.point_reach.make, with the driver's JSON config as a dict; its report as a dict, its
// success matrix as a numpy array, and report.json with the pictures.

#include "continual_handle.hpp"
#include "convert.hpp"

#include "cider/continual/continual_report.hpp"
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

// The settings the driver applies before its --config (the suite's target entropy and BC weight,
// from the first task's suite; the preset: presets.hpp; the method's: online_methods.hpp), with
// the dict's fields over them, its "ewc" and "offline" sections into `baselines`. An "operator"
// section (the driver config's) must match the tasks' own operator rules, which cider.bullet.make sets.
RunConfig continual_config(const std::vector<EnvHandle>& envs, const std::string& preset, const OnlineMethod& method,
                           const py::handle& config, BaselineOptions& baselines, cider::json& operator_settings) {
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
  RunConfig base;
  base.loop.rlpd.target_entropy = info.target_entropy;
  base.loop.rlpd.bc_weight = info.bc_weight;
  base = config_errors_as_value_errors([&] { return with_preset(base, info.presets(preset)); });
  if (preset == "quick") baselines = quick_baseline_options();
  method.configure(base, baselines);
  return config_errors_as_value_errors([&] {
    baselines = take_baseline_options(j, baselines, "");
    return run_config_from_json(j, base);
  });
}

// The stage's fields under their JSON names (those of the run directory's progress).
py::dict stage_dict(const cider::StageResult& r) { return py::dict(from_json(cider::write_fields(r))); }

}  // namespace

ContinualHandle::ContinualHandle(std::vector<EnvHandle> envs, const std::string& preset, const py::handle& config, std::uint64_t seed,
                                 const std::string& run_dir, std::string method, bool verbose)
    : envs_(std::move(envs)), seed_(seed), method_(std::move(method)) {
  const OnlineMethod* online = find_online_method(method_);
  if (!online)
    throw py::value_error("Continual: method '" + method_ + "' is not one of " + online_method_names() +
                          " (the offline methods run in cider_continual)");
  config_ = continual_config(envs_, preset, *online, config, baselines_, operator_settings_);
  std::vector<cider::ContinualTask> tasks;
  for (const EnvHandle& e : envs_) tasks.push_back(e.task());
  progress_ = std::make_unique<PythonProgress>(verbose);
  MethodRun run = online->build(config_, baselines_);
  loop_ = std::make_unique<cider::ContinualLoop<float>>(tasks, std::move(run.method), config_.loop, seed, run_dir, progress_.get());
  cider::StageHooks<float> hooks;  // the method's observers, then the Python callbacks
  hooks.before_stage = [this, inner = std::move(run.hooks.before_stage)](cider::ContinualLoop<float>& loop, std::size_t k) {
    if (inner) inner(loop, k);
    if (before_stage) before_stage(k);
  };
  hooks.after_training = [this, inner = std::move(run.hooks.after_training)](cider::ContinualLoop<float>& loop, std::size_t k,
                                                                             cider::OnlineTrainer<float>& trainer) {
    if (inner) inner(loop, k, trainer);
    if (after_training) after_training(k);
  };
  loop_->set_hooks(std::move(hooks));
}
ContinualHandle::~ContinualHandle() = default;

cider::json ContinualHandle::config_json() const {
  cider::json j = to_json(config_);
  j.update(find_online_method(method_)->recorded_options(baselines_));
  if (!operator_settings_.is_null()) j["operator"] = operator_settings_;
  return j;
}

cider::RunReport ContinualHandle::report() const {
  std::vector<std::string> names;
  for (const cider::ContinualTask& t : loop_->tasks()) names.push_back(t.name);
  return cider::make_run_report(method_, config_json(), seed_, names, loop_->results(), config_.loop.eval_sets, config_.loop.eval_episodes,
                                double(config_.loop.trainer.max_env_steps));
}

void bind_continual(py::module_& m) {
  py::class_<ContinualHandle>(m, "Continual",
                              "The continual stage loop running `method` (as --method: cider, finetune, replay, ewc or experts) "
                              "over `tasks`, in that order. config: a dict with the "
                              "driver's --config fields (rlpd, trainer, archive, distill_ratio, ewc, ...; `cider_continual run "
                              "--print-config` prints them all) over the paper's defaults with the suite's target entropy and BC "
                              "weight, the driver's preset ('paper' or 'quick', as --preset) and the method's settings. After every stage the learner, archives and progress are saved under run_dir; a new "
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
      .def("distill_update", [](ContinualHandle& h) { return h.loop().retention_update(); },
           "One update of the retention objective (in a before_stage callback of a stage k > 0); returns its loss.")
      .def("evaluate_task", [](ContinualHandle& h, std::size_t i) {
             if (i >= h.loop().tasks().size()) throw py::index_error("evaluate_task: no task " + std::to_string(i));
             return h.loop().evaluate_task(i);
           }, py::arg("task"), "The current policy's deterministic success rate on task `task`, one value per evaluation set.")
      .def_property_readonly("learner", [](ContinualHandle& h) {
             cider::ContinualLoop<float>* loop = &h.loop();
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
