// Built against cider::core alone: every core header compiles with what cider::core links, and a
// parameter takes a gradient through the tape. Prints the version, the parameter count, the value
// of sum(W) and the sum of its gradient.
#include "core_headers.hpp"  // every header of the install, which holds only the core's

#include <iostream>

static_assert(__cplusplus >= 201703L, "cider::core must bring C++17");

int main() {
  cider::ParamStore<float> store;
  const cider::ParamRef w = store.add("actor", "W", 3, 2);
  store.value(w).setConstant(1.5f);

  cider::Tape<float> tape;
  tape.reset(store.mask_of({"actor"}));
  const cider::Var<float> loss = cider::sum(tape.param(store, w));
  tape.backward(loss);

  std::cout << "cider " << CIDER_VERSION_STRING << " core params " << store.num_values() << " sum "
            << loss.value()(0, 0) << " grad " << store.grads(w.group).sum() << "\n";
  return 0;
}
