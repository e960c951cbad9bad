#pragma once
// The parts a continual method is made of. The stage loop (ContinualLoop) calls each at fixed
// points of stage k; a method is a composition of them (ContinualMethod, built by the functions of
// methods.hpp or a user's own), any part absent:
//   ReplayPolicy        what stage k's online buffer starts with (Finetune+Replay: every
//                       archived transition of tasks < k);
//   RetentionObjective  a second update stream interleaved with RL, updates_per_learner_step()
//                       updates per learner step, on its own tape, Adam (adam()) and gradient
//                       routing (the router's distill stream) (CIDER: distillation from the
//                       frozen teacher; only for k > 0);
//   Regulariser         a change to the RL updates themselves (EWC: a penalty on the actor's
//                       gradient) and what it must learn from a finished task.
// Finetune has no part, CIDER a retention objective, Finetune+Replay a replay policy, EWC a
// regulariser. A part must be deterministic given its StageContext (the run's seed, the stage,
// the archives, the learner), so that a resumed run re-runs an interrupted stage exactly; a part
// that keeps state across stages saves it under ctx.run_dir and reads it back in begin_stage.

#include "cider/algo/online_trainer.hpp"
#include "cider/data/archive_store.hpp"
#include "cider/optim/adam.hpp"

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace cider {

// One task of the sequence: its environment and operator (not owned).
struct ContinualTask {
  std::string name;
  Env* env;
  Operator* op;
};

// What the stage loop shows a part: valid for the duration of the call.
template <class T>
struct StageContext {
  std::size_t stage;  // k, 0-based
  const std::vector<ContinualTask>& tasks;
  Rlpd<T>& learner;
  const ArchiveStore& archives;  // the finished tasks' archives: tasks < k (< k + 1 once stage k is archived)
  const std::filesystem::path& run_dir;
  std::uint64_t seed;  // the run's seed
};

class ReplayPolicy {
 public:
  virtual ~ReplayPolicy() = default;
  // How many transitions preload() adds (the online buffer grows by as many).
  virtual Eigen::Index preload_size(const ArchiveStore& archives) const = 0;
  // Appends them to the stage's fresh online buffer before training; the stage's own archive skips them.
  virtual void preload(const ArchiveStore& archives, ReplayBuffer& online) const = 0;
  // Whether the actor's RL loss sees them too (false: only the stage's own transitions and its
  // demonstrations; the critics see every row either way).
  virtual bool actor_sees_preloaded() const { return true; }
};

template <class T>
class RetentionObjective {
 public:
  virtual ~RetentionObjective() = default;
  // Stage ctx.stage >= 1 is about to train: ctx.learner still holds the previous stage's policy
  // (the teacher) and ctx.archives the earlier tasks'.
  virtual void begin_stage(const StageContext<T>& ctx) = 0;
  // How many updates follow each learner step (u_ID / u_RL; 0.5: one every other step).
  virtual double updates_per_learner_step() const = 0;
  // The retention stream's optimiser, made afresh for each stage.
  virtual AdamConfig adam() const = 0;
  // One update's loss (1x1), built on `tape`, already reset with the retention stream's mask; the
  // loop runs backward and the stream's Adam step.
  virtual Var<T> loss(Tape<T>& tape, ActorCritic<T>& student) = 0;
  // After the stage's training: per earlier task, how far the policy moved (the stage result's
  // drift); empty if the objective has no such measure.
  virtual std::vector<double> drift(const StageContext<T>& ctx) {
    (void)ctx;
    return {};
  }
};

template <class T>
class Regulariser {
 public:
  virtual ~Regulariser() = default;
  // Before stage ctx.stage trains, after its learner is set up (e.g. install a gradient hook).
  virtual void begin_stage(const StageContext<T>& ctx) = 0;
  // After the stage's training, before its task is archived (e.g. EWC's Fisher on its data).
  virtual void end_training(const StageContext<T>& ctx, OnlineTrainer<T>& trainer) = 0;
};

// A continual method: its parts, each optional (none: Finetune).
template <class T>
struct ContinualMethod {
  std::shared_ptr<RetentionObjective<T>> retention;
  std::shared_ptr<Regulariser<T>> regulariser;
  std::shared_ptr<const ReplayPolicy> replay;
};

}  // namespace cider
