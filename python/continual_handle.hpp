#pragma once
// The stage loop the module hands out as cider.Continual (continual.cpp), and the data views of
// its archives and teacher cache (data.cpp).

#include "handles.hpp"
#include "online_methods.hpp"

#include "cider/continual/continual_loop.hpp"
#include "cider/eval/report.hpp"

#include <functional>

namespace cider_python {

// A ContinualLoop over envs from the module's suites, which it keeps alive, running the driver's
// method of that name (online_methods.hpp) with its config (see continual.cpp), and Python
// callbacks for the loop's stage hooks.
class ContinualHandle {
 public:
  ContinualHandle(std::vector<EnvHandle> envs, const std::string& preset, const pybind11::handle& config, std::uint64_t seed,
                  const std::string& run_dir, std::string method, bool verbose);
  ~ContinualHandle();

  cider::ContinualLoop<float>& loop() const { return *loop_; }
  // The full configuration, with the tasks' operator rules (if any) as the driver writes them.
  cider::json config_json() const;
  // The report of the stages completed so far, as the driver makes it.
  cider::RunReport report() const;

  std::function<void(std::size_t)> before_stage, after_training;

 private:
  std::vector<EnvHandle> envs_;
  RunConfig config_;
  BaselineOptions baselines_;
  cider::json operator_settings_;
  std::uint64_t seed_;
  std::string method_;
  std::unique_ptr<cider::ProgressSink> progress_;
  std::unique_ptr<cider::ContinualLoop<float>> loop_;
};

// Owned copies of the store's archives, as cider.Archive objects.
pybind11::list archive_snapshots(const cider::ArchiveStore& store);
// The loop's teacher cache as a dict of float32 arrays (copies), or None outside a distillation stage.
pybind11::object teacher_cache_snapshot(const cider::ContinualLoop<float>& loop);

}  // namespace cider_python
