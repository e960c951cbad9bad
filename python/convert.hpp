#pragma once
// Conversions between Python values and cider's: numpy arrays <-> Eigen vectors and observations,
// dicts <-> JSON. Every check raises a Python exception (TypeError for a wrong type or dtype,
// ValueError for a wrong shape or value) that names `what` and what was expected.

#include "cider/core/env.hpp"
#include "cider/detail/json.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <memory>
#include <string>

namespace cider_python {

namespace py = pybind11;

// "float64 array of shape (3, 2)", "list" ...: how a value looked, for error messages.
inline std::string describe(const py::handle& value) {
  if (py::isinstance<py::array>(value)) {
    const py::array a = py::reinterpret_borrow<py::array>(value);
    std::string shape;
    for (py::ssize_t d = 0; d < a.ndim(); ++d) shape += (d ? ", " : "") + std::to_string(a.shape(d));
    if (a.ndim() == 1) shape += ",";
    return std::string(py::str(a.dtype())) + " array of shape (" + shape + ")";
  }
  return std::string(py::str(py::type::handle_of(value).attr("__name__")));
}

// A float vector of `size` entries from a 1-D float array (or a list of floats); NaN and Inf pass
// through, for the C++ checks to name. Float64 values are rounded to float32.
inline cider::Vector float_vector(const py::handle& value, Eigen::Index size, const std::string& what) {
  const std::string expected = "expected a float32 or float64 array of shape (" + std::to_string(size) + ",)";
  py::array a;
  try {
    a = py::module_::import("numpy").attr("asarray")(value);
  } catch (const py::error_already_set&) {
    throw py::type_error(what + ": " + expected + ", found " + describe(value));
  }
  if (a.dtype().kind() != 'f') throw py::type_error(what + ": " + expected + ", found " + describe(a));
  if (a.ndim() != 1 || a.shape(0) != size) throw py::value_error(what + ": " + expected + ", found " + describe(a));
  const auto f = py::array_t<float, py::array::forcecast>::ensure(a);
  cider::Vector v(size);
  for (Eigen::Index i = 0; i < size; ++i) v(i) = f.at(i);
  return v;
}

// One camera image: a uint8 array of shape (C, H, W) or (C*H*W,).
inline std::vector<std::uint8_t> camera_image(const py::handle& value, const cider::CameraSpec& camera, const std::string& what) {
  const std::string expected = "expected a uint8 array of shape (" + std::to_string(camera.channels) + ", " +
                               std::to_string(camera.height) + ", " + std::to_string(camera.width) + ")";
  if (!py::isinstance<py::array>(value)) throw py::type_error(what + ": " + expected + ", found " + describe(value));
  const py::array a = py::reinterpret_borrow<py::array>(value);
  if (!a.dtype().is(py::dtype::of<std::uint8_t>())) throw py::type_error(what + ": " + expected + ", found " + describe(a));
  const bool chw = a.ndim() == 3 && a.shape(0) == camera.channels && a.shape(1) == camera.height && a.shape(2) == camera.width;
  const bool flat = a.ndim() == 1 && a.shape(0) == camera.pixels();
  if (!chw && !flat) throw py::value_error(what + ": " + expected + ", found " + describe(a));
  const auto c = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
  return std::vector<std::uint8_t>(c.data(), c.data() + camera.pixels());
}

// An observation for `spec`: the state array alone when the spec has no camera, else a dict
// {"state": array, <camera name>: uint8 array, ...}, as Env.reset and Env.step return them.
inline cider::Observation observation(const py::handle& value, const cider::ObservationSpec& spec, const std::string& what) {
  cider::Observation obs;
  if (spec.cameras.empty()) {
    if (py::isinstance<py::dict>(value)) {
      const py::dict d = py::reinterpret_borrow<py::dict>(value);
      if (!d.contains("state")) throw py::value_error(what + ": expected a 'state' entry");
      obs.state = float_vector(d["state"], spec.state_dim, what + "['state']");
    } else {
      obs.state = float_vector(value, spec.state_dim, what);
    }
    return obs;
  }
  if (!py::isinstance<py::dict>(value))
    throw py::type_error(what + ": expected a dict with 'state' and the cameras' images, found " + describe(value));
  const py::dict d = py::reinterpret_borrow<py::dict>(value);
  if (!d.contains("state")) throw py::value_error(what + ": expected a 'state' entry");
  obs.state = float_vector(d["state"], spec.state_dim, what + "['state']");
  for (const cider::CameraSpec& c : spec.cameras) {
    if (!d.contains(c.name.c_str())) throw py::value_error(what + ": expected an entry '" + c.name + "' (its camera image)");
    obs.images.push_back(camera_image(d[c.name.c_str()], c, what + "['" + c.name + "']"));
  }
  return obs;
}

// Moves `value` to the heap and returns a numpy array over it (no copy of the data).
template <class Container, class Scalar = typename Container::value_type>
py::array_t<Scalar> owning_array(Container&& value, std::vector<py::ssize_t> shape) {
  auto* owned = new Container(std::move(value));
  py::capsule free(owned, [](void* p) { delete static_cast<Container*>(p); });
  return py::array_t<Scalar>(shape, owned->data(), free);
}

inline py::array_t<float> vector_array(cider::Vector&& v) {
  const py::ssize_t n = v.size();
  return owning_array<cider::Vector, float>(std::move(v), {n});
}

// An observation as Env.reset returns it (see observation()); the arrays own the moved data.
inline py::object observation_object(cider::Observation&& obs, const cider::ObservationSpec& spec) {
  py::array_t<float> state = vector_array(std::move(obs.state));
  if (spec.cameras.empty()) return std::move(state);
  py::dict d;
  d["state"] = state;
  for (std::size_t i = 0; i < spec.cameras.size(); ++i) {
    const cider::CameraSpec& c = spec.cameras[i];
    d[c.name.c_str()] = owning_array(std::move(obs.images[i]), {c.channels, c.height, c.width});
  }
  return std::move(d);
}

// A read-only numpy view of `rows` x `cols` values that Eigen keeps column-major with `stride`
// values between columns: numpy shape (cols, rows), C order, so one row per column (transition).
// `owner` keeps the memory alive.
template <class Scalar>
py::array column_view(const Scalar* data, Eigen::Index rows, Eigen::Index cols, Eigen::Index stride, py::handle owner) {
  py::array a(py::dtype::of<Scalar>(), {py::ssize_t(cols), py::ssize_t(rows)},
              {py::ssize_t(stride * sizeof(Scalar)), py::ssize_t(sizeof(Scalar))}, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}
template <class Scalar>
py::array vector_view(const Scalar* data, Eigen::Index size, py::handle owner) {
  py::array a(py::dtype::of<Scalar>(), {py::ssize_t(size)}, {py::ssize_t(sizeof(Scalar))}, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// A dict (or None: an empty object) as JSON; NaN, Inf and values JSON cannot hold raise.
inline cider::json to_json(const py::handle& value, const std::string& what) {
  if (value.is_none()) return cider::json::object();
  std::string text;
  try {
    text = py::str(py::module_::import("json").attr("dumps")(value, py::arg("allow_nan") = false));
  } catch (py::error_already_set& e) {
    throw py::value_error(what + ": expected a dict of JSON values (numbers, strings, bools, lists, dicts; no NaN), found " +
                          describe(value) + " (" + e.what() + ")");
  }
  return cider::json::parse(text);
}

// Calls f(), turning the std::runtime_error a config reader throws for an unknown field or a
// wrong type into a ValueError with the same message (out-of-range values already are).
template <class F>
auto config_errors_as_value_errors(F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const std::runtime_error& e) {
    throw py::value_error(e.what());
  }
}

inline py::object from_json(const cider::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

}  // namespace cider_python
