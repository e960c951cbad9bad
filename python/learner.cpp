// cider.Learner (the RLPD learner of cider/algo/rlpd.hpp) and cider.ReplayBuffer: act(), one
// learner step on two buffers, parameters as numpy views, save and resume.

#include "convert.hpp"
#include "handles.hpp"

#include "cider/algo/config_json.hpp"
#include "cider/algo/teacher_cache.hpp"

#include <pybind11/stl.h>

namespace cider_python {
namespace {

cider::ObservationSpec spec_of(int state_dim, const std::vector<std::tuple<std::string, int, int, int>>& cameras) {
  cider::ObservationSpec spec{state_dim, {}};
  for (const auto& [name, c, h, w] : cameras) spec.cameras.push_back({name, c, h, w});
  cider::check_observation_spec(spec, "observation spec");
  return spec;
}

// The RLPD config from a dict of RlpdConfig's JSON fields (the driver config's "rlpd" section)
// over `base`.
cider::RlpdConfig rlpd_config(const py::handle& config, cider::RlpdConfig base) {
  const cider::json j = to_json(config, "config");
  return config_errors_as_value_errors([&] {
    cider::read_config(j, "config", base);
    base.validate("config");
    return base;
  });
}

py::dict stats_dict(const cider::RlpdStats& s) {
  return py::dict(py::arg("critic_loss") = s.critic_loss, py::arg("actor_loss") = s.actor_loss, py::arg("temperature") = s.temperature,
                  py::arg("entropy") = s.entropy, py::arg("q_mean") = s.q_mean, py::arg("target_mean") = s.target_mean,
                  py::arg("target_entropy_term") = s.target_entropy_term);
}

// {group name: read-only float32 view of its contiguous values}.
py::dict parameter_views(LearnerHandle& h, py::handle owner) {
  const cider::ParamStore<float>& store = h.learner().model().store;
  py::dict d;
  for (int g = 0; g < store.num_groups(); ++g)
    d[store.group_at(g).name.c_str()] = vector_view(store.values(g).data(), store.values(g).size(), owner);
  return d;
}

void check_buffers(cider::Rlpd<float>& learner, const cider::ReplayBuffer& online, const cider::ReplayBuffer& demo) {
  const cider::ActorCritic<float>& m = learner.model();
  for (const cider::ReplayBuffer* b : {&online, &demo})
    if (b->spec().state_dim != m.spec().state_dim || b->spec().cameras.size() != m.spec().cameras.size() ||
        b->action_dim() != m.action_dim())
      throw std::invalid_argument("Learner.step: a buffer's observation or action size differs from the learner's (state_dim " +
                                  std::to_string(m.spec().state_dim) + ", action_dim " + std::to_string(m.action_dim()) + ")");
  if (online.empty() && demo.empty()) throw std::invalid_argument("Learner.step: both buffers are empty");
}

}  // namespace

void bind_learner(py::module_& m) {
  py::class_<BufferHandle>(m, "ReplayBuffer",
                           "A ring of transitions (cider/data/replay_buffer.hpp). The array properties are read-only numpy views "
                           "of its memory (no copy), one row per stored transition.")
      .def(py::init([](const EnvHandle& env, long long capacity) {
             return BufferHandle{std::make_shared<cider::ReplayBuffer>(env.env().observation_spec(), env.env().action_dim(), capacity)};
           }),
           py::arg("env"), py::arg("capacity"))
      .def(py::init([](int state_dim, int action_dim, long long capacity, const std::vector<std::tuple<std::string, int, int, int>>& cameras) {
             return BufferHandle{std::make_shared<cider::ReplayBuffer>(spec_of(state_dim, cameras), action_dim, capacity)};
           }),
           py::arg("state_dim"), py::arg("action_dim"), py::arg("capacity"), py::arg("cameras") = std::vector<std::tuple<std::string, int, int, int>>{})
      .def("add",
           [](BufferHandle& b, const py::handle& obs, const py::handle& action, double reward, const py::handle& next_obs, bool terminated,
              bool truncated, bool intervened) {
             cider::ReplayBuffer& r = *b.buffer;
             r.add(observation(obs, r.spec(), "ReplayBuffer.add(observation)"),
                   float_vector(action, r.action_dim(), "ReplayBuffer.add(action)"), reward,
                   observation(next_obs, r.spec(), "ReplayBuffer.add(next_observation)"), terminated, truncated, intervened);
           },
           py::arg("observation"), py::arg("action"), py::arg("reward"), py::arg("next_observation"), py::arg("terminated"),
           py::arg("truncated") = false, py::arg("intervened") = false)
      .def("__len__", [](const BufferHandle& b) { return b.get().size(); })
      .def_property_readonly("capacity", [](const BufferHandle& b) { return b.get().capacity(); })
      .def_property_readonly("action_dim", [](const BufferHandle& b) { return b.get().action_dim(); })
      .def_property_readonly("states", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return column_view(r.states().data(), r.states().rows(), r.size(), r.states().rows(), self);
      })
      .def_property_readonly("next_states", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return column_view(r.next_states().data(), r.next_states().rows(), r.size(), r.next_states().rows(), self);
      })
      .def_property_readonly("actions", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return column_view(r.actions().data(), r.actions().rows(), r.size(), r.actions().rows(), self);
      })
      .def_property_readonly("rewards", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return vector_view(r.rewards().data(), r.size(), self);
      })
      .def_property_readonly("terminated", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return vector_view(r.terminated().data(), r.size(), self);
      })
      .def_property_readonly("truncated", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return vector_view(r.truncated().data(), r.size(), self);
      })
      .def_property_readonly("intervened", [](py::object self) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        return vector_view(r.intervened().data(), r.size(), self);
      })
      .def("images", [](py::object self, std::size_t camera) {
        const cider::ReplayBuffer& r = self.cast<const BufferHandle&>().get();
        const auto& img = r.images().at(camera);
        return column_view(img.data(), img.rows(), r.size(), img.rows(), self);
      }, py::arg("camera"), "Camera `camera`'s images, uint8 of shape (N, C*H*W).");

  py::class_<LearnerHandle>(m, "Learner",
                            "The RLPD learner (cider/algo/rlpd.hpp): encoder, tanh-Gaussian actor, critic ensemble, temperature.\n"
                            "config: a dict of the driver config's 'rlpd' fields over the paper's defaults (for an env: with "
                            "its suite's target entropy and BC weight, as the driver sets them).")
      .def(py::init([](const EnvHandle& env, const py::object& config, std::uint64_t seed) {
             cider::RlpdConfig base;
             base.target_entropy = env.suite_info().target_entropy;
             base.bc_weight = env.suite_info().bc_weight;
             return LearnerHandle(std::make_unique<cider::Rlpd<float>>(env.env().observation_spec(), env.env().action_dim(),
                                                                       rlpd_config(config, base), seed));
           }),
           py::arg("env"), py::arg("config") = py::none(), py::arg("seed") = 1)
      .def(py::init([](int state_dim, int action_dim, const py::object& config, std::uint64_t seed,
                       const std::vector<std::tuple<std::string, int, int, int>>& cameras) {
             return LearnerHandle(std::make_unique<cider::Rlpd<float>>(spec_of(state_dim, cameras), action_dim, rlpd_config(config, {}), seed));
           }),
           py::arg("state_dim"), py::arg("action_dim"), py::arg("config") = py::none(), py::arg("seed") = 1,
           py::arg("cameras") = std::vector<std::tuple<std::string, int, int, int>>{})
      .def("act",
           [](LearnerHandle& h, const py::handle& obs, bool deterministic) {
             const cider::ActorCritic<float>& model = h.learner().model();
             cider::Vector a = h.act(observation(obs, model.spec(), "Learner.act(observation)"), deterministic);
             return vector_array(std::move(a));
           },
           py::arg("observation"), py::arg("deterministic") = true,
           "The policy's action for one observation: tanh of the mean, or a sample (seeded by seed_actions).")
      .def("seed_actions", &LearnerHandle::seed, py::arg("seed"), "Seeds the generator of act(deterministic=False).")
      .def("step",
           [](LearnerHandle& h, const BufferHandle& online, const BufferHandle& demo) {
             check_buffers(h.learner(), online.get(), demo.get());
             return stats_dict(h.learner().step(online.get(), demo.get()));
           },
           py::arg("online"), py::arg("demo"),
           "One learner step (critic_actor_ratio updates) on symmetric batches from the two buffers; returns its statistics.")
      .def("save",
           [](LearnerHandle& h, const std::string& dir) {
             cider::CheckpointWriter w(dir);
             h.learner().save(w);
             w.commit();
           },
           py::arg("dir"), "Parameters, the three optimisers and the sampling generator, as a checkpoint directory.")
      .def("load",
           [](LearnerHandle& h, const std::string& dir) {
             const cider::CheckpointReader r(dir);
             cider::CheckpointRestore restore(r);
             h.learner().stage_restore(r, restore);
             restore.commit();
           },
           py::arg("dir"), "Resumes from save(dir): the next step is the one the saved learner would have made.")
      .def("parameters", [](py::object self) { return parameter_views(self.cast<LearnerHandle&>(), self); },
           "{group: read-only float32 view of the group's values}; groups: encoder, actor, critic, temperature, "
           "encoder_target, critic_target.")
      .def("parameter_hash",
           [](LearnerHandle& h, const std::vector<std::string>& groups) { return cider::parameter_hash(h.learner().model().store, groups); },
           py::arg("groups") = std::vector<std::string>{cider::groups::encoder, cider::groups::actor},
           "FNV-1a over the named groups' values (default: the deployable policy, the teacher cache's key).")
      .def_property_readonly("alpha", [](LearnerHandle& h) { return h.learner().model().alpha(); })
      .def_property_readonly("config", [](LearnerHandle& h) { return from_json(cider::to_json(h.learner().config())); });
}

}  // namespace cider_python
