#pragma once
// Distillation losses between a student policy and cached teacher outputs, all on the pre-tanh
// Gaussian parameters (mu, log sigma) and averaged over the batch (1x1 result):
//   reverse KL  KL(student || teacher)  (the paper's default)
//   forward KL  KL(teacher || student)
//   NLL         -log pi_student(tanh(mu_T)), the squashed density of the teacher's mean action
//   MSE         sum over action dims of (tanh(mu_S) - tanh(mu_T))^2
// Because tanh is a bijection, the KL terms equal the KL between the squashed policies.

#include "cider/autodiff/fused.hpp"
#include "cider/nn/gaussian_policy.hpp"

#include <string>

namespace cider {

enum class DistillLoss { ReverseKL, ForwardKL, NLL, MSE };

inline DistillLoss distill_loss_from_string(const std::string& s) {
  if (s == "reverse_kl") return DistillLoss::ReverseKL;
  if (s == "forward_kl") return DistillLoss::ForwardKL;
  if (s == "nll") return DistillLoss::NLL;
  if (s == "mse") return DistillLoss::MSE;
  throw std::invalid_argument("distillation loss '" + s + "' is not one of reverse_kl, forward_kl, nll, mse");
}
inline std::string to_string(DistillLoss l) {
  switch (l) {
    case DistillLoss::ReverseKL: return "reverse_kl";
    case DistillLoss::ForwardKL: return "forward_kl";
    case DistillLoss::NLL: return "nll";
    case DistillLoss::MSE: return "mse";
  }
  return "?";
}

template <class T>
Var<T> distill_loss(DistillLoss kind, const GaussianParams<T>& student, Var<T> teacher_mean, Var<T> teacher_log_std) {
  switch (kind) {
    case DistillLoss::ReverseKL: return mean(gaussian_kl(student.mean, student.log_std, teacher_mean, teacher_log_std));
    case DistillLoss::ForwardKL: return mean(gaussian_kl(teacher_mean, teacher_log_std, student.mean, student.log_std));
    case DistillLoss::NLL: {
      // -log N(mu_T; mu_S, sigma_S) + log(1 - tanh(mu_T)^2): the second term is the squashing
      // Jacobian at the teacher's action, constant in the student, computed stably as
      // 2 (log 2 - u - softplus(-2u)) with tape operations, so that it differentiates in u too.
      const Var<T> u = teacher_mean;
      const Var<T> log_det =
          scale(colwise_sum(add_scalar(softplus(scale(u, T(-2))) + u, T(-0.69314718055994530942))), T(-2));
      return -mean(gaussian_log_prob(student.mean, student.log_std, u) - log_det);
    }
    case DistillLoss::MSE: return mean(colwise_sum(square(tanh(student.mean) - tanh(teacher_mean))));
  }
  throw std::invalid_argument("distill_loss: unknown loss");
}

}  // namespace cider
