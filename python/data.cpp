// Archives, teacher caches and run reports from Python: cider.Archive (its transitions as a
// cider.ReplayBuffer of numpy views), cider.load_archive / load_archives, cider.load_teacher_cache
// and cider.read_report (report.json, validated, as a dict).

#include "continual_handle.hpp"
#include "convert.hpp"

#include "cider/continual/teacher_distillation.hpp"
#include "cider/data/archive_store.hpp"

#include <pybind11/stl.h>

namespace cider_python {
namespace {

struct ArchiveHandle {
  std::string task;
  long long source_transitions = 0;
  BufferHandle transitions;
};

ArchiveHandle handle_of(cider::Archive&& a) {
  return {a.task, a.source_transitions, BufferHandle{std::make_shared<cider::ReplayBuffer>(std::move(a.transitions))}};
}

// A float32 array of shape (N, action_dim) with the bytes of an action_dim x N column-major matrix.
py::array_t<float> rows_array(cider::Matrix<float>&& m) {
  const py::ssize_t rows = m.rows(), cols = m.cols();
  return owning_array<cider::Matrix<float>, float>(std::move(m), {cols, rows});
}

py::dict cache_dict(std::vector<cider::TeacherCache<float>::Task> tasks, const std::string& hash) {
  py::list list;
  for (cider::TeacherCache<float>::Task& t : tasks)
    list.append(py::dict(py::arg("mean") = rows_array(std::move(t.mean)), py::arg("log_std") = rows_array(std::move(t.log_std))));
  return py::dict(py::arg("teacher_hash") = hash, py::arg("tasks") = list);
}

// A saved teacher cache (<run_dir>/teacher_cache), every tensor checked against the manifest.
py::dict load_teacher_cache(const std::string& dir) {
  const cider::CheckpointReader r(dir);
  const std::string where = dir + "/manifest.json: meta";
  if (cider::json_get<std::string>(r.meta(), "kind", where) != "cider.teacher_cache")
    throw std::runtime_error(where + ": kind is not 'cider.teacher_cache'");
  const auto sizes = cider::json_get<std::vector<long long>>(r.meta(), "sizes", where);
  std::vector<cider::TeacherCache<float>::Task> tasks;
  for (std::size_t i = 0; i < sizes.size(); ++i) {
    const std::string task = "task" + std::to_string(i);
    const cider::Shape& shape = r.tensor(task + "/mean").shape();
    if (shape.size() != 2 || shape[0] != std::size_t(sizes[i]))
      throw std::runtime_error(dir + ": tensor '" + task + "/mean' does not have the shape (" + std::to_string(sizes[i]) + ", action_dim)");
    const Eigen::Index rows = Eigen::Index(shape[1]), cols = Eigen::Index(shape[0]);
    cider::TeacherCache<float>::Task t{cider::Matrix<float>(rows, cols), cider::Matrix<float>(rows, cols)};
    r.copy_to(task + "/mean", shape, t.mean.data(), "the teacher cache");
    r.copy_to(task + "/log_std", shape, t.log_std.data(), "the teacher cache");
    tasks.push_back(std::move(t));
  }
  return cache_dict(std::move(tasks), cider::json_get<std::string>(r.meta(), "teacher_hash", where));
}

}  // namespace

py::list archive_snapshots(const cider::ArchiveStore& store) {
  py::list list;
  for (const cider::Archive& a : store.archives()) list.append(handle_of(cider::Archive(a)));
  return list;
}

py::object teacher_cache_snapshot(const cider::ContinualLoop<float>& loop) {
  const auto* distillation = dynamic_cast<const cider::TeacherDistillation<float>*>(loop.method().retention.get());
  if (!distillation || distillation->teacher_cache().tasks().empty()) return py::none();
  const cider::TeacherCache<float>& cache = distillation->teacher_cache();
  return cache_dict(cache.tasks(), cider::detail::checksum_string(cache.hash()));
}

void bind_data(py::module_& m) {
  py::class_<ArchiveHandle>(m, "Archive", "A finished task's bounded archive (cider/data/archive_store.hpp).")
      .def_readonly("task", &ArchiveHandle::task)
      .def_readonly("source_transitions", &ArchiveHandle::source_transitions, "how many transitions the selection chose from")
      .def_readonly("transitions", &ArchiveHandle::transitions, "a cider.ReplayBuffer; its arrays are views (no copy)")
      .def("__len__", [](const ArchiveHandle& a) { return a.transitions.get().size(); })
      .def("__repr__", [](const ArchiveHandle& a) {
        return "<cider.Archive " + a.task + ": " + std::to_string(a.transitions.get().size()) + " transitions>";
      });
  m.def("load_archive", [](const std::string& dir) { return handle_of(cider::load_archive(dir)); }, py::arg("dir"),
        "One archive directory (manifest.json and one .npy per field), validated.");
  m.def("load_archives", [](const std::string& run_dir) {
    cider::ArchiveStore store(std::filesystem::path(run_dir) / "archives");
    store.load();
    return archive_snapshots(store);
  }, py::arg("run_dir"), "Every archive of a run directory (<run_dir>/archives), in stage order.");
  m.def("load_teacher_cache", &load_teacher_cache, py::arg("dir"),
        "A saved teacher cache (<run_dir>/teacher_cache): {'teacher_hash': str, 'tasks': [{'mean', 'log_std'}: float32 "
        "(N, action_dim), pre-tanh]}, row j for archive state j.");
  m.def("read_report", [](const std::string& path) { return from_json(cider::to_json(cider::read_report(path))); }, py::arg("path"),
        "A run's report.json (or its directory), validated, as a dict.");
}

}  // namespace cider_python
