#pragma once
// The finite-difference Jacobian check of the autodiff tests: the op's Jacobian in double must
// match the numerical one (check_jacobian's own tolerance) and be within 1e-6 everywhere.
#include <doctest/doctest.h>

#include "cider/autodiff/grad_check.hpp"

#include <vector>

namespace cider::test {

template <class Build>
void expect_jacobian(Build&& build, const std::vector<Matrix<double>>& inputs) {
  const GradCheckResult r = check_jacobian(build, inputs);
  INFO(r.worst);
  CHECK(r.ok);
  CHECK(r.max_abs_error < 1e-6);
}

}  // namespace cider::test
