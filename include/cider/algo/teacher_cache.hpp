#pragma once
// The frozen teacher's Gaussian outputs on every archived state, computed once before a stage.
//
// build() runs encoder + policy (the teacher is the current policy at the start of the stage, so
// no copy of its parameters is needed) over each archive in chunks and keeps (mean, log_std) per
// task, keyed by a hash of the teacher's parameters. save()/load() persist the cache as a
// checkpoint directory next to the archives; load() refuses a cache whose hash, task count or
// sizes differ, so a stale cache is rebuilt instead of used. drift() measures how far a policy has
// moved from the cached teacher on each archive.

#include "cider/autodiff/fused.hpp"
#include "cider/autodiff/tape.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/algo/observation_batch.hpp"
#include "cider/nn/encoder.hpp"
#include "cider/nn/gaussian_policy.hpp"

namespace cider {

// FNV-1a over the values of the named groups (the deployable policy: encoder and actor).
template <class T>
std::uint64_t parameter_hash(const ParamStore<T>& store, const std::vector<std::string>& group_names) {
  detail::Fnv1a64 h;
  for (const std::string& name : group_names) {
    const auto& v = store.values(store.require_group(name));
    h.update(name);
    h.update(v.data(), std::size_t(v.size()) * sizeof(T));
  }
  return h.value();
}

template <class T>
class TeacherCache {
 public:
  struct Task {
    Matrix<T> mean;     // action_dim x N, pre-tanh
    Matrix<T> log_std;  // action_dim x N
  };

  // Runs the teacher over every archive; `hash` identifies the teacher (see parameter_hash).
  void build(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, const ParamStore<T>& store,
             const std::vector<Archive>& archives, std::uint64_t hash, Eigen::Index chunk = 1024) {
    tasks_.clear();
    for (const Archive& a : archives) append(encoder, policy, store, a, hash, chunk);
  }

  // Adds the teacher's outputs on one more archive, keeping the earlier tasks' (which may come
  // from earlier teachers); `hash` then identifies the cache by its newest teacher.
  void append(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, const ParamStore<T>& store, const Archive& archive,
              std::uint64_t hash, Eigen::Index chunk = 1024) {
    hash_ = hash;
    Task task{Matrix<T>(policy.action_dim(), archive.transitions.size()), Matrix<T>(policy.action_dim(), archive.transitions.size())};
    for_each_chunk(encoder, policy, store, archive.transitions, chunk, batch_, [&](Tape<T>&, const GaussianParams<T>& p, Eigen::Index start) {
      task.mean.middleCols(start, p.mean.cols()) = p.mean.value();
      task.log_std.middleCols(start, p.mean.cols()) = p.log_std.value();
    });
    tasks_.push_back(std::move(task));
  }

  // How far a policy has moved from the cached teacher: for each archive, the mean over its
  // states of KL(policy || teacher) (the reverse KL that CIDER minimises). The archives must be
  // the ones the cache was built from.
  std::vector<double> drift(const Encoder<T>& encoder, const GaussianPolicy<T>& policy, const ParamStore<T>& store,
                            const std::vector<Archive>& archives, Eigen::Index chunk = 1024) {
    if (archives.size() != tasks_.size()) throw std::invalid_argument("TeacherCache::drift: archives differ from the cache's");
    std::vector<double> kl;
    for (std::size_t i = 0; i < archives.size(); ++i) {
      const Task& teacher = tasks_[i];
      if (teacher.mean.cols() != archives[i].transitions.size() || teacher.mean.rows() != policy.action_dim() ||
          teacher.log_std.rows() != teacher.mean.rows() || teacher.log_std.cols() != teacher.mean.cols())
        throw std::invalid_argument("TeacherCache::drift: archive " + std::to_string(i) + " or the policy differs in size from the cache's");
      double sum = 0;
      for_each_chunk(encoder, policy, store, archives[i].transitions, chunk, batch_, [&](Tape<T>& tape, const GaussianParams<T>& p, Eigen::Index start) {
        const Eigen::Index n = p.mean.cols(), d = p.mean.rows();
        const Var<T> k = gaussian_kl(p.mean, p.log_std, tape.view(teacher.mean.data() + start * d, d, n),
                                     tape.view(teacher.log_std.data() + start * d, d, n));
        sum += double(k.value().sum());
      });
      kl.push_back(teacher.mean.cols() > 0 ? sum / double(teacher.mean.cols()) : 0.0);
    }
    return kl;
  }

  void save(const std::filesystem::path& dir) const {
    CheckpointWriter w(dir);
    json sizes = json::array();
    for (std::size_t i = 0; i < tasks_.size(); ++i) {
      w.add_matrix("task" + std::to_string(i) + "/mean", tasks_[i].mean);
      w.add_matrix("task" + std::to_string(i) + "/log_std", tasks_[i].log_std);
      sizes.push_back(tasks_[i].mean.cols());
    }
    // json{...}, not a bare braced list: assigned in a template, clang 14 leaks the old value.
    w.meta() = json{{"kind", "cider.teacher_cache"}, {"teacher_hash", detail::checksum_string(hash_)}, {"sizes", sizes}};
    w.commit();
  }

  // Loads a saved cache if it was built by the teacher `hash` over archives of these sizes;
  // returns false (leaving this cache untouched) if it is missing or stale. A cache whose
  // tensors do not have the archives' shapes (action_dim x size) or hold NaN or Inf is corrupt:
  // CheckpointError.
  bool load(const std::filesystem::path& dir, std::uint64_t hash, const std::vector<Archive>& archives) {
    return load(dir, &hash, archives);
  }

  // The same for a cache built by any teacher.
  bool load_any_teacher(const std::filesystem::path& dir, const std::vector<Archive>& archives) { return load(dir, nullptr, archives); }

  const std::vector<Task>& tasks() const { return tasks_; }
  std::uint64_t hash() const { return hash_; }

 private:
  bool load(const std::filesystem::path& dir, const std::uint64_t* hash, const std::vector<Archive>& archives) {
    if (!std::filesystem::exists(dir / "manifest.json")) return false;
    const CheckpointReader r(dir);
    const std::string where = (dir / "manifest.json").string() + ": meta";
    if (json_get<std::string>(r.meta(), "kind", where) != "cider.teacher_cache")
      throw std::runtime_error(where + ": kind is not 'cider.teacher_cache'");
    const std::string saved_hash = json_get<std::string>(r.meta(), "teacher_hash", where);
    if (hash && saved_hash != detail::checksum_string(*hash)) return false;
    const auto sizes = json_get<std::vector<long long>>(r.meta(), "sizes", where);
    if (sizes.size() != archives.size()) return false;
    for (std::size_t i = 0; i < sizes.size(); ++i)
      if (sizes[i] != archives[i].transitions.size()) return false;
    std::vector<Task> loaded;
    for (std::size_t i = 0; i < sizes.size(); ++i) {
      const Eigen::Index rows = archives[i].transitions.action_dim(), cols = Eigen::Index(sizes[i]);
      const std::string task = "task" + std::to_string(i), owner = "the teacher cache of archive " + std::to_string(i);
      Task t{Matrix<T>(rows, cols), Matrix<T>(rows, cols)};
      r.copy_to(task + "/mean", Shape{std::size_t(cols), std::size_t(rows)}, t.mean.data(), owner);
      r.copy_to(task + "/log_std", Shape{std::size_t(cols), std::size_t(rows)}, t.log_std.data(), owner);
      r.check_restored(owner, [&] {  // a network's outputs on finite states are finite
        for (const auto& [name, m] : {std::pair{"mean", &t.mean}, std::pair{"log_std", &t.log_std}})
          if (!m->allFinite()) throw std::invalid_argument("tensor '" + task + "/" + name + "' contains NaN or Inf");
      });
      loaded.push_back(std::move(t));
    }
    tasks_ = std::move(loaded);
    hash_ = hash ? *hash : 0;  // any teacher's: unknown until append() names the newest
    return true;
  }

  std::vector<Task> tasks_;
  std::uint64_t hash_ = 0;
  ObservationBatch<T> batch_;
};

}  // namespace cider
