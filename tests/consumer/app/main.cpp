// Prints the cider version and round-trips a ParamStore through a checkpoint in argv[1].
#if __has_include(<cider/cider.hpp>)
#include <cider/cider.hpp>
#else
#include <cider/core/params.hpp>
#endif
#include <cider/data/model_checkpoint.hpp>
#include <cider/version.hpp>

#include <iostream>

static_assert(__cplusplus >= 201703L, "cider::cider must bring C++17");

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: app <checkpoint directory>\n";
    return 2;
  }
  cider::ParamStore<float> store;
  const cider::ParamRef w = store.add("actor", "W", 3, 2);
  store.value(w).setConstant(1.5f);
  cider::save_checkpoint(argv[1], store);

  cider::ParamStore<float> loaded;
  const cider::ParamRef lw = loaded.add("actor", "W", 3, 2);
  cider::load_checkpoint(argv[1], loaded);
  std::cout << "cider " << CIDER_VERSION_STRING << " params " << loaded.num_values() << " sum " << loaded.value(lw).sum()
            << "\n";
  return loaded.value(lw) == store.value(w) ? 0 : 1;
}
