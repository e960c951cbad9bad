// The Python module `cider` (pybind11): environments, the RLPD learner, the continual stage loop,
// archives, teacher caches and reports. docs/user-guide.md, "From Python", shows its use.

#include "cider/version.hpp"
#include "handles.hpp"

PYBIND11_MODULE(cider, m) {
  m.doc() = "cider: continual reinforcement learning on robots (CIDER), from Python";
  m.attr("__version__") = CIDER_VERSION_STRING;
  cider_python::bind_envs(m);
  cider_python::bind_learner(m);
  cider_python::bind_continual(m);
  cider_python::bind_data(m);
}
