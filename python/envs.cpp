// cider.Env and the task families: cider.bullet (the six Bullet tasks) and cider.point_reach,
// made by name through the driver's make_suite, so that each env and its scripted operator are
// the ones `cider_continual run` trains on.

#include "convert.hpp"
#include "handles.hpp"

#include <pybind11/stl.h>

#include <algorithm>

namespace cider_python {
namespace {

py::dict spec_dict(const cider::Env& env) {
  const cider::ObservationSpec spec = env.observation_spec();
  py::list cameras;
  for (const cider::CameraSpec& c : spec.cameras)
    cameras.append(py::dict(py::arg("name") = c.name, py::arg("shape") = py::make_tuple(c.channels, c.height, c.width)));
  return py::dict(py::arg("state_dim") = spec.state_dim, py::arg("cameras") = cameras);
}

py::object reset(EnvHandle& h, std::uint64_t seed) {
  cider::Env& env = h.env();
  env.set_operator(h.operator_enabled() ? h.op() : nullptr);
  cider::Observation obs = env.reset(seed);
  h.needs_reset = false;
  return observation_object(std::move(obs), env.observation_spec());
}

py::tuple step(EnvHandle& h, const py::handle& action) {
  cider::Env& env = h.env();
  if (h.needs_reset) throw std::logic_error(env.name() + ": step() before reset(seed)");
  const cider::Vector a = float_vector(action, env.action_dim(), env.name() + ": step(action)");
  env.set_operator(h.operator_enabled() ? h.op() : nullptr);
  cider::StepResult r = env.step(a);
  py::dict info;
  info["intervened"] = r.intervened;
  info["success"] = r.success;
  info["action"] = vector_array(std::move(r.action));
  for (const auto& [key, value] : r.info) info[key.c_str()] = value;
  return py::make_tuple(observation_object(std::move(r.observation), env.observation_spec()), r.reward, r.terminated, r.truncated, info);
}

// The operator's own action in the current state (a step of a demonstration), or None.
py::object operator_action(EnvHandle& h) {
  cider::Env& env = h.env();
  if (h.needs_reset) throw std::logic_error(env.name() + ": operator_action() before reset(seed)");
  std::optional<cider::Vector> a = h.op()->demonstrate(env.last_observation());
  if (!a) return py::none();
  return vector_array(std::move(*a));
}

// Env `index` of a suite built by make_suite(name, ...); the suite's other envs are built too
// (cheap), which keeps every task's construction the driver's.
EnvHandle suite_env(const std::string& suite, int num_tasks, std::size_t index, double clearance_mm, const py::handle& operator_rules,
                    bool with_operator) {
  const cider::json rules = operator_rules.is_none() ? cider::json(nullptr) : to_json(operator_rules, "operator_rules");
  auto s = config_errors_as_value_errors(
      [&] { return std::make_shared<Suite>(make_suite(suite, num_tasks, std::to_string(index), clearance_mm, rules, "operator_rules")); });
  return EnvHandle(std::move(s), index, with_operator);
}

#ifdef CIDER_HAVE_BULLET
std::vector<std::string> bullet_tasks() {
  std::vector<std::string> names;
  for (const cider_bullet::TaskSpec& t : cider_bullet::all_tasks()) names.push_back(t.name);
  return names;
}

EnvHandle make_bullet(const std::string& name, const std::string& observation, const py::object& clearance_mm,
                      const py::object& operator_rules, bool with_operator) {
  cider_bullet::task_by_name(name);  // an unknown name: std::invalid_argument listing the known ones
  if (observation != "perception" && observation != "depth" && observation != "pixels")
    throw std::invalid_argument("observation must be 'perception', 'depth' or 'pixels', not '" + observation + "'");
  const std::vector<std::string> names = bullet_tasks();
  const std::size_t index = std::size_t(std::find(names.begin(), names.end(), name) - names.begin());
  const double mm = clearance_mm.is_none() ? -1 : clearance_mm.cast<double>();
  if (!clearance_mm.is_none() && !(mm >= 0 && mm <= 10))
    throw std::invalid_argument("clearance_mm: expected a value in [0, 10] (mm per side), found " + std::to_string(mm));
  return suite_env(observation == "perception" ? "bullet" : "bullet_" + observation, 0, index, mm, operator_rules, with_operator);
}
#endif

}  // namespace

void bind_envs(py::module_& m) {
  py::class_<EnvHandle>(m, "Env",
                        "An episodic task with actions in (-1, 1)^action_dim and, optionally, its scripted operator in the loop.\n"
                        "reset(seed) -> observation; step(action) -> (observation, reward, terminated, truncated, info).\n"
                        "An observation is a float32 array (state), or a dict {'state': ..., <camera>: uint8 (C, H, W)}.")
      .def_property_readonly("name", [](const EnvHandle& h) { return h.env().name(); })
      .def_property_readonly("action_dim", [](const EnvHandle& h) { return h.env().action_dim(); })
      .def_property_readonly("max_episode_steps", [](const EnvHandle& h) { return h.env().max_episode_steps(); })
      .def_property_readonly("observation_spec", [](const EnvHandle& h) { return spec_dict(h.env()); },
                             "{'state_dim': int, 'cameras': [{'name': str, 'shape': (C, H, W)}]}")
      .def_property("operator_enabled", &EnvHandle::operator_enabled, &EnvHandle::set_operator_enabled,
                    "whether step() lets the scripted operator take over (info['intervened'] marks its steps)")
      .def("reset", &reset, py::arg("seed"), "Starts an episode; the same seed gives the same episode.")
      .def("step", &step, py::arg("action"),
           "Applies a float array of shape (action_dim,); info has 'intervened', 'success', 'action' (the one executed) "
           "and the task's own entries.")
      .def("operator_action", &operator_action, "The scripted operator's demonstration action in the current state, or None.")
      .def("close", &EnvHandle::close, "Releases the simulator; later calls raise RuntimeError.")
      .def_property_readonly("closed", &EnvHandle::closed)
      .def("__enter__", [](EnvHandle& h) -> EnvHandle& { return h; }, py::return_value_policy::reference)
      .def("__exit__", [](EnvHandle& h, py::args) { h.close(); })
      .def("__repr__", [](const EnvHandle& h) { return h.closed() ? std::string("<cider.Env closed>") : "<cider.Env " + h.env().name() + ">"; });

  py::module_ pr = m.def_submodule("point_reach", "The PointReach family: a point reaching one of n goals (no simulator).");
  pr.def("tasks", [](int num_tasks) {
    std::vector<std::string> names;
    for (const std::string& n : make_suite("point_reach", num_tasks, "").names) names.push_back(n);
    return names;
  }, py::arg("num_tasks") = 3, "The names of the family's tasks (reach0 ... reach<n-1>).");
  pr.def("make", [](int task, int num_tasks, bool with_operator) {
    if (num_tasks < 1 || task < 0 || task >= num_tasks)
      throw std::invalid_argument("point_reach.make: expected 0 <= task < num_tasks, found task " + std::to_string(task) + ", num_tasks " +
                                  std::to_string(num_tasks));
    return suite_env("point_reach", num_tasks, std::size_t(task), -1, py::none(), with_operator);
  }, py::arg("task"), py::arg("num_tasks") = 3, py::arg("operator") = true,
     "Task `task` of the n-task family, as `cider_continual run --suite point_reach --tasks n` builds it.");

  py::module_ bullet = m.def_submodule("bullet", "The six Bullet manipulation tasks, with their scripted operators.");
#ifdef CIDER_HAVE_BULLET
  bullet.attr("available") = true;
  bullet.def("tasks", &bullet_tasks, "The six task names in the paper's order.");
  bullet.def("make", &make_bullet, py::arg("name"), py::arg("observation") = "perception", py::arg("clearance_mm") = py::none(),
             py::arg("operator_rules") = py::none(), py::arg("operator") = true,
             "A Bullet task by name, as `cider_continual run --suite bullet` (observation='perception'), bullet_depth "
             "('depth') or bullet_pixels ('pixels': two RGB wrist views) builds it. clearance_mm: extra clearance per side (None: the driver's default). operator_rules: "
             "the takeover rules, the fields of the driver config's 'operator' section. operator: whether step() lets "
             "the scripted operator take over.");
#else
  bullet.attr("available") = false;
  bullet.def("tasks", [] { return std::vector<std::string>{}; }, "Empty: this build has no Bullet.");
  bullet.def("make", [](const std::string&, py::args, py::kwargs) -> EnvHandle {
    throw std::runtime_error("cider.bullet.make: this build has no Bullet (libbullet-dev)");
  });
#endif
  py::module_ sys = py::module_::import("sys");
  sys.attr("modules")["cider.point_reach"] = pr;
  sys.attr("modules")["cider.bullet"] = bullet;
}

}  // namespace cider_python
