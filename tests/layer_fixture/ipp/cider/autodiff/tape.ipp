// An implementation file (.ipp, not .hpp) of autodiff/ that includes nn/, a higher layer:
// check_layers.py must refuse it.
#include <cider/nn/mlp.hpp>
