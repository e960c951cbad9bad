// The probe built with AVX-512 (COMPILE_OPTIONS in tests/CMakeLists.txt).
#ifndef __AVX512F__
#error "probe_avx512.cpp must be compiled with AVX-512 (-mavx512f)"
#endif
#define PROBE_NS avx512_tu
#include "probe_definitions.hpp"
