#pragma once
// The data an experts run leaves for the offline baselines. A ContinualLoop run of
// independent single-task experts (methods::finetune(), scratch_every_stage = true, unbounded
// archives, expert_snapshot_hooks) writes, per task k in learning order, every transition of its
// HIL-RL stage to <run_dir>/archives/kk-<task>/ and its policy to <run_dir>/experts/kk/.
// load_expert_run() reads them back for a given task sequence and refuses, naming the file or the
// task, anything that does not fit: a missing archive or expert, an archive of another task (a
// different order or suite), or a bounded archive (a subset of the stage's transitions).

#include "cider/baselines/offline.hpp"

#include <filesystem>

namespace cider {

template <class T>
struct ExpertRunData {
  std::vector<Archive> datasets;            // one per task, in the given order
  std::vector<PolicySnapshot<T>> experts;   // one per task, or empty when not asked for
};

template <class T>
ExpertRunData<T> load_expert_run(const std::filesystem::path& run_dir, const std::vector<std::string>& tasks, bool with_experts) {
  const auto require = [&](const std::filesystem::path& manifest, const std::string& what) {
    if (!std::filesystem::exists(manifest))
      throw std::runtime_error(manifest.string() + " not found: no " + what + " (is " + run_dir.string() +
                               " the run directory of a finished experts run on this task sequence?)");
  };
  const std::filesystem::path root = run_dir / "archives";
  ExpertRunData<T> data;
  for (std::size_t k = 0; k < tasks.size(); ++k) {
    const std::string which = "task " + std::to_string(k) + " '" + tasks[k] + "'";
    const std::filesystem::path dir = root / ArchiveStore::directory_name(k, tasks[k]);
    require(dir / "manifest.json", "dataset of " + which);
    Archive a = load_archive(dir);
    if (a.task != tasks[k]) throw std::runtime_error(dir.string() + " is the dataset of task '" + a.task + "', not of " + which);
    if (a.transitions.size() != a.source_transitions)
      throw std::runtime_error(dir.string() + " holds " + std::to_string(a.transitions.size()) + " of the stage's " +
                               std::to_string(a.source_transitions) + " transitions (a bounded archive); the offline baselines need " +
                               "every transition: record the experts with unbounded archives (archive.capacity 0)");
    data.datasets.push_back(std::move(a));
    if (with_experts) {
      const std::filesystem::path e = expert_snapshot_dir(run_dir, k);
      require(e / "manifest.json", "expert policy of " + which);
      data.experts.push_back(load_policy_snapshot<T>(e));
    }
  }
  std::size_t stored = 0;
  for (const auto& e : std::filesystem::directory_iterator(root))
    stored += e.is_directory() && e.path().filename().string().front() != '.' && std::filesystem::exists(e.path() / "manifest.json");
  if (stored != tasks.size())
    throw std::runtime_error(root.string() + " holds the datasets of " + std::to_string(stored) + " tasks, this sequence has " +
                             std::to_string(tasks.size()) + " (recorded with another task order or suite?)");
  return data;
}

}  // namespace cider
