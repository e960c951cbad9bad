#pragma once
// A model's state in a checkpoint (checkpoint.hpp's format): the values of a ParamStore as
// "<prefix>/<group>/<tensor>" and an Adam's moments and settings as "optim/<name>/...", written
// with add_params/add_adam and staged into an all-or-nothing CheckpointRestore with
// stage_params/stage_adam; save_checkpoint/load_checkpoint do both for one store and its Adams.

#include "cider/core/params.hpp"
#include "cider/data/checkpoint.hpp"
#include "cider/optim/adam.hpp"

#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace cider {

namespace detail {

inline std::string param_tensor_name(const std::string& prefix, const std::string& group, const std::string& tensor) {
  return prefix + "/" + group + "/" + tensor;
}

inline std::string optimiser_prefix(const std::string& name) {
  if (name.empty() || name.find('/') != std::string::npos)
    throw CheckpointError("optimiser name '" + name + "' must be non-empty and contain no '/'");
  return "optim/" + name;
}

// Every tensor of a ParamStore with its checkpoint name and .npy shape (cols, rows).
template <class T, class F>
void for_each_param_tensor(const ParamStore<T>& store, const std::string& prefix, F&& f) {
  for (int g = 0; g < store.num_groups(); ++g)
    for (const auto& t : store.group_at(g).tensors)
      f(g, t, param_tensor_name(prefix, store.group_at(g).name, t.name), Shape{std::size_t(t.cols), std::size_t(t.rows)});
}

inline void reject_unexpected(const CheckpointReader& reader, const std::string& prefix, const std::set<std::string>& expected,
                              const std::string& owner) {
  for (const std::string& name : reader.names_under(prefix))
    if (!expected.count(name))
      reader.fail("extra tensor '" + name + "' (" + shape_string(reader.tensor(name).shape()) + " " +
                  dtype_name(reader.tensor(name).dtype()) + "): " + owner + " has no such tensor");
}

}  // namespace detail

// Adds every tensor of every group as "<prefix>/<group>/<tensor>" (values only, not gradients).
template <class T>
void add_params(CheckpointWriter& writer, const ParamStore<T>& store, const std::string& prefix = "params") {
  detail::for_each_param_tensor(store, prefix, [&](int g, const auto& t, const std::string& name, Shape shape) {
    writer.add(name, std::move(shape), store.values(g).data() + t.offset);
  });
}

// Adds an Adam's state as "optim/<name>/<group>/m" and ".../v" (shape (n,)), and 0-d tensors
// "optim/<name>/steps" (int64), "lr", "beta1", "beta2", "eps" (float64).
template <class T>
void add_adam(CheckpointWriter& writer, const std::string& name, const Adam<T>& opt, const ParamStore<T>& store) {
  const std::string prefix = detail::optimiser_prefix(name);
  for (const auto& s : opt.state()) {
    const std::string group = prefix + "/" + store.group_at(s.group).name;
    writer.add(group + "/m", Shape{std::size_t(s.m.size())}, s.m.data());
    writer.add(group + "/v", Shape{std::size_t(s.v.size())}, s.v.data());
  }
  writer.add_scalar(prefix + "/steps", std::int64_t(opt.steps()));
  writer.add_scalar(prefix + "/lr", opt.config().lr);
  writer.add_scalar(prefix + "/beta1", opt.config().beta1);
  writer.add_scalar(prefix + "/beta2", opt.config().beta2);
  writer.add_scalar(prefix + "/eps", opt.config().eps);
}

// Stages a ParamStore's values (every tensor under `prefix`, none missing, none extra, shapes and
// dtypes as the store's) and, separately, an Adam's state (its beta1, beta2 and eps must equal the
// checkpoint's; steps, lr and the moments are restored). The values are copied aside now; commit()
// copies them into the existing buffers (same sizes: no allocation, addresses stay valid), so the
// targets must not be resized between staging and commit().
template <class T>
CheckpointRestore& stage_params(CheckpointRestore& restore, ParamStore<T>& store, const std::string& prefix = "params") {
  const CheckpointReader& reader = restore.reader();
  std::vector<VectorX<T>> staged;
  for (int g = 0; g < store.num_groups(); ++g) staged.push_back(store.values(g));
  std::set<std::string> expected;
  detail::for_each_param_tensor(store, prefix, [&](int g, const auto& t, const std::string& name, const Shape& shape) {
    expected.insert(name);
    reader.copy_to(name, shape, staged[g].data() + t.offset, "the model");
  });
  detail::reject_unexpected(reader, prefix, expected, "the model");
  return restore.on_commit([&store, staged = std::move(staged)] {
    for (int g = 0; g < int(staged.size()); ++g) store.values(g) = staged[g];
  });
}

template <class T>
CheckpointRestore& stage_adam(CheckpointRestore& restore, const std::string& name, Adam<T>& opt, const ParamStore<T>& store) {
  const CheckpointReader& reader = restore.reader();
  const std::string prefix = detail::optimiser_prefix(name);
  if (reader.names_under(prefix).empty()) reader.fail("has no optimiser '" + name + "' (no tensors under '" + prefix + "/')");
  const std::string owner = "optimiser '" + name + "'";
  const AdamConfig& c = opt.config();
  using Setting = std::pair<const char*, double>;
  for (const auto& [key, mine] : std::initializer_list<Setting>{{"beta1", c.beta1}, {"beta2", c.beta2}, {"eps", c.eps}})
    if (const double theirs = reader.scalar<double>(prefix + "/" + key, owner); theirs != mine)
      reader.fail(owner + ": " + key + ": the model has " + json(mine).dump() + ", the checkpoint has " + json(theirs).dump());
  const std::int64_t steps = reader.scalar<std::int64_t>(prefix + "/steps", owner);
  const double lr = reader.scalar<double>(prefix + "/lr", owner);
  reader.check_restored(owner, [&] {
    AdamConfig restored = c;
    restored.lr = lr;
    restored.validate("Adam");
    Adam<T>::check_steps(steps);
  });
  std::set<std::string> expected;
  for (const char* key : {"steps", "lr", "beta1", "beta2", "eps"}) expected.insert(prefix + "/" + key);
  std::vector<std::pair<VectorX<T>, VectorX<T>>> staged;
  for (const auto& s : opt.state()) {
    const std::string group = prefix + "/" + store.group_at(s.group).name;
    const Shape shape{std::size_t(s.m.size())};
    staged.emplace_back(VectorX<T>(s.m.size()), VectorX<T>(s.v.size()));
    reader.copy_to(group + "/m", shape, staged.back().first.data(), owner);
    reader.copy_to(group + "/v", shape, staged.back().second.data(), owner);
    reader.check_restored(owner, [&] { Adam<T>::check_moments(staged.back().first, staged.back().second, group); });
    expected.insert(group + "/m");
    expected.insert(group + "/v");
  }
  detail::reject_unexpected(reader, prefix, expected, owner);
  return restore.on_commit([&opt, staged = std::move(staged), steps, lr] {
    for (std::size_t i = 0; i < staged.size(); ++i) {
      opt.state()[i].m = staged[i].first;
      opt.state()[i].v = staged[i].second;
    }
    opt.set_steps(steps);
    opt.set_lr(lr);
  });
}

template <class T>
using NamedAdams = std::vector<std::pair<std::string, Adam<T>*>>;
template <class T>
using NamedConstAdams = std::vector<std::pair<std::string, const Adam<T>*>>;

// Saves a ParamStore and named Adams (e.g. {{"critic", &critic_opt}}) with `meta`, atomically.
template <class T>
void save_checkpoint(const std::filesystem::path& dir, const ParamStore<T>& store, const NamedConstAdams<T>& optimisers = {},
                     json meta = json::object()) {
  CheckpointWriter writer(dir);
  add_params(writer, store);
  for (const auto& [name, opt] : optimisers) add_adam(writer, name, *opt, store);
  writer.meta() = std::move(meta);
  writer.commit();
}

// Loads into an existing model all-or-nothing (see CheckpointRestore) and returns the meta object.
template <class T>
json load_checkpoint(const std::filesystem::path& dir, ParamStore<T>& store, const NamedAdams<T>& optimisers = {}) {
  const CheckpointReader reader(dir);
  CheckpointRestore restore(reader);
  stage_params(restore, store);
  for (const auto& [name, opt] : optimisers) stage_adam(restore, name, *opt, store);
  restore.commit();
  return reader.meta();
}

}  // namespace cider
