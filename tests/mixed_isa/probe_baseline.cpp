// The probe built for plain x86-64, without AVX-512 (COMPILE_OPTIONS in tests/CMakeLists.txt).
#ifdef __AVX512F__
#error "probe_baseline.cpp must be compiled without AVX-512 (-march=x86-64)"
#endif
#define PROBE_NS baseline_tu
#include "probe_definitions.hpp"
