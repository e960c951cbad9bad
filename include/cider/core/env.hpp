#pragma once
// The environment interface a robot stack implements. The library never depends on a simulator:
// Bullet tasks (examples/), a real robot driver and the plain-C++ test tasks all implement Env.

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider {

using Vector = Eigen::VectorXf;

// One camera stream: channels x height x width, uint8, stored C-order (channel-major).
struct CameraSpec {
  std::string name;
  int channels = 1;
  int height = 0;
  int width = 0;
  int pixels() const { return channels * height * width; }
};

// What the policy sees: a float state vector (proprio + perception) and zero or more cameras.
struct ObservationSpec {
  int state_dim = 0;
  std::vector<CameraSpec> cameras;
};

inline constexpr long long kMaxStateDim = 1 << 20;
inline constexpr int kMaxActionDim = 1 << 16;
inline constexpr long long kMaxCameraChannels = 256;
inline constexpr long long kMaxCameraSide = 8192;
inline constexpr long long kMaxCameraPixels = 1 << 26;  // channels x height x width: pixels() cannot overflow

// A spec within the limits above: every size positive (state_dim may be 0), so that buffers
// can be sized from it. Throws std::invalid_argument naming `where` and the field.
inline void check_observation_spec(const ObservationSpec& spec, const std::string& where) {
  const auto require = [&](long long v, long long lo, long long hi, const std::string& field) {
    if (v < lo || v > hi)
      throw std::invalid_argument(where + "." + field + ": expected a value in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                  "], found " + std::to_string(v));
  };
  require(spec.state_dim, 0, kMaxStateDim, "state_dim");
  for (std::size_t i = 0; i < spec.cameras.size(); ++i) {
    const CameraSpec& c = spec.cameras[i];
    const std::string at = "cameras[" + std::to_string(i) + "]";
    require(c.channels, 1, kMaxCameraChannels, at + ".channels");
    require(c.height, 1, kMaxCameraSide, at + ".height");
    require(c.width, 1, kMaxCameraSide, at + ".width");
    require(static_cast<long long>(c.channels) * c.height * c.width, 1, kMaxCameraPixels, at + ": channels x height x width");
  }
}

struct Observation {
  Vector state;
  std::vector<std::vector<std::uint8_t>> images;  // one per camera, CameraSpec layout
};

struct StepResult {
  Observation observation;
  double reward = 0.0;
  bool terminated = false;  // reached an absorbing state (success, failure): no bootstrap
  bool truncated = false;   // time limit: bootstrap from the next observation
  bool success = false;
  bool intervened = false;  // the operator replaced the policy's action
  Vector action;            // the action actually executed (policy's or operator's), clamped to [-1, 1]
  std::map<std::string, double> info;
};

// Whoever may take over: a human at a real robot, or a scripted operator in simulation.
// Called before every step with the current observation and the policy's proposal; returning an
// action replaces the proposal, and the step is marked as intervened.
class Operator {
 public:
  virtual ~Operator() = default;
  // A new episode began from `episode_seed`; an operator with random behaviour can reseed from it
  // so that episodes stay reproducible.
  virtual void on_reset(const Observation&, std::uint64_t /*episode_seed*/) {}
  virtual std::optional<Vector> intervene(const Observation& observation, const Vector& proposed) = 0;
  // The operator's own action in this state, for recording full demonstrations; an operator that
  // cannot demonstrate (a human who only corrects) returns nothing.
  virtual std::optional<Vector> demonstrate(const Observation&) { return std::nullopt; }
};

// Episodic environment with a shared continuous action space in (-1, 1)^action_dim.
// Implementations override do_reset/do_step; step() validates the action, consults the operator
// hook and marks intervened steps. Episodes end on terminated or truncated.
class Env {
 public:
  virtual ~Env() = default;

  virtual ObservationSpec observation_spec() const = 0;
  virtual int action_dim() const = 0;
  virtual int max_episode_steps() const = 0;
  virtual std::string name() const = 0;

  // Every episode is reproducible from its seed.
  const Observation& reset(std::uint64_t seed) {
    last_ = do_reset(seed);
    check_observation(last_);
    if (operator_) operator_->on_reset(last_, seed);
    return last_;
  }

  // Checks the proposal and the operator's replacement alike, then the simulator's result.
  StepResult step(const Vector& proposed) {
    check_action(proposed, "action");
    std::optional<Vector> replacement;
    if (operator_) replacement = operator_->intervene(last_, proposed);
    if (replacement) check_action(*replacement, "operator's action");
    const Vector action = (replacement ? *replacement : proposed).cwiseMax(-1.f).cwiseMin(1.f);
    StepResult result = do_step(action);
    result.action = action;
    result.intervened = replacement.has_value();
    check_observation(result.observation);
    if (!std::isfinite(result.reward))
      throw std::runtime_error(name() + ": reward is " + std::to_string(result.reward) + ", expected a finite number");
    last_ = result.observation;
    return result;
  }

  // The operator hook; nullptr removes it. The Env does not own the operator.
  void set_operator(Operator* op) { operator_ = op; }
  Operator* get_operator() const { return operator_; }
  const Observation& last_observation() const { return last_; }

 protected:
  virtual Observation do_reset(std::uint64_t seed) = 0;
  virtual StepResult do_step(const Vector& action) = 0;

 private:
  // An action has action_dim() finite entries; `what` names whose it is.
  void check_action(const Vector& a, const char* what) const {
    if (a.size() != action_dim())
      throw std::invalid_argument(name() + ": " + what + " has " + std::to_string(a.size()) + " entries, expected " +
                                  std::to_string(action_dim()));
    if (!a.allFinite()) throw std::invalid_argument(name() + ": " + what + " contains NaN or Inf");
  }
  void check_observation(const Observation& obs) const {
    const ObservationSpec spec = observation_spec();
    if (obs.state.size() != spec.state_dim)
      throw std::runtime_error(name() + ": observation state has " + std::to_string(obs.state.size()) +
                               " entries, spec says " + std::to_string(spec.state_dim));
    if (!obs.state.allFinite()) throw std::runtime_error(name() + ": observation state contains NaN or Inf");
    if (obs.images.size() != spec.cameras.size())
      throw std::runtime_error(name() + ": observation has " + std::to_string(obs.images.size()) +
                               " images, spec says " + std::to_string(spec.cameras.size()));
    for (std::size_t i = 0; i < obs.images.size(); ++i)
      if (static_cast<int>(obs.images[i].size()) != spec.cameras[i].pixels())
        throw std::runtime_error(name() + ": camera '" + spec.cameras[i].name + "' image has " +
                                 std::to_string(obs.images[i].size()) + " bytes, spec says " +
                                 std::to_string(spec.cameras[i].pixels()));
  }

  Operator* operator_ = nullptr;
  Observation last_;
};

}  // namespace cider
