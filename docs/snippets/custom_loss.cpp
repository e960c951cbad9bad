// User guide, section 4: a custom loss, trained, then checked against finite differences.
#include <cider/cider.hpp>

#include <cstdio>
#include <random>

using namespace cider;

template <class T>
struct Student {
  ParamStore<T> store;
  Encoder<T> encoder;        // group "encoder"
  GaussianPolicy<T> policy;  // group "actor"
  Student(int state_dim, int action_dim, int width, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    EncoderConfig ec;
    ec.state_dim = state_dim;
    ec.trunk_features = width;
    encoder = Encoder<T>(store, groups::encoder, ec, rng);
    PolicyConfig pc;
    pc.trunk.hidden = {width, width};
    pc.action_dim = action_dim;
    policy = GaussianPolicy<T>(store, groups::actor, encoder.out_features(), pc, rng);
  }
};

// states: state_dim x B; teacher_mean, teacher_log_std: action_dim x B.
template <class T>
Var<T> student_loss(Tape<T>& tape, Student<T>& s, const Matrix<T>& states, const Matrix<T>& teacher_mean,
                    const Matrix<T>& teacher_log_std, T penalty) {
  const auto view = [&](const Matrix<T>& m) { return tape.view(m.data(), m.rows(), m.cols()); };
  const GaussianParams<T> p = s.policy.forward(tape, s.store, s.encoder.forward(tape, s.store, view(states)));
  const Var<T> kl = mean(gaussian_kl(p.mean, p.log_std, view(teacher_mean), view(teacher_log_std)));
  return kl + scale(mean(colwise_sum(square(tanh(p.mean)))), penalty);
}

int main() {
  const int state_dim = 16, action_dim = 6, batch = 256;
  Student<float> student(state_dim, action_dim, 256, 1);
  const GroupMask mask = GradientRouter::preset("default").mask(streams::distill, student.store);
  Adam<float> adam(student.store, mask, AdamConfig{1e-3});

  const Matrix<float> A = Matrix<float>::Random(action_dim, state_dim) * 0.5f;  // teacher mean = A s
  Matrix<float> states(state_dim, batch), teacher_mean(action_dim, batch);
  const Matrix<float> teacher_log_std = Matrix<float>::Constant(action_dim, batch, -1.f);
  Tape<float> tape;  // this loss stream's tape, reused every step
  for (int step = 0; step < 300; ++step) {
    states.setRandom();  // refilled in place: same shapes, no allocation
    teacher_mean.noalias() = A * states;
    tape.reset(mask);
    const Var<float> loss = student_loss(tape, student, states, teacher_mean, teacher_log_std, 1e-3f);
    tape.backward(loss);
    adam.step(student.store);  // updates encoder + actor, then zeroes their gradients
    if (step % 100 == 0) std::printf("step %d loss %.4f\n", step, loss.value()(0, 0));
  }

  // The same loss in double, on a small student: parameter gradients vs central differences.
  Student<double> small(state_dim, action_dim, 8, 2);
  const Matrix<double> s = Matrix<double>::Random(state_dim, 4), mu = Matrix<double>::Random(action_dim, 4);
  const Matrix<double> ls = Matrix<double>::Constant(action_dim, 4, -1.0);
  const GradCheckResult r = check_param_gradient(small.store, small.store.mask_of({"encoder", "actor"}),
      [&](Tape<double>& t, ParamStore<double>&) { return student_loss(t, small, s, mu, ls, 1e-3); });
  std::printf("parameter gradients %s (max abs error %.1e)\n", r.ok ? "ok" : r.worst.c_str(), r.max_abs_error);

  // Gradients with respect to inputs: check_gradient differentiates a composition of the inputs.
  const GradCheckResult k = check_gradient(
      [](Tape<double>&, const std::vector<Var<double>>& v) {
        return mean(gaussian_kl(v[0], v[1], v[2], v[3])) + scale(mean(colwise_sum(square(tanh(v[0])))), 1e-3);
      },
      {mu, ls, Matrix<double>::Random(action_dim, 4), Matrix<double>::Random(action_dim, 4)});
  std::printf("input gradients %s\n", k.ok ? "ok" : k.worst.c_str());
  return r.ok && k.ok ? 0 : 1;
}
