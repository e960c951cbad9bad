#pragma once
// The library's continual methods, each a function composing parts (continual_method.hpp) from
// the parts' own configs; a user's method is a function like these (docs/user-guide.md):
//   finetune()     no part: the online loop alone;
//   cider(c)       TeacherDistillation: distillation from the frozen previous policy on
//                  task-balanced archived states, interleaved with RL (Algorithm 1 of the paper);
//   replay(c)      ArchiveReplay: every archived transition of the earlier tasks in the online
//                  buffer (Finetune+Replay; unbounded archives replay every old transition);
//   ewc(c)         EwcRegulariser: the EWC penalty on the actor (Finetune+EWC).
// The independent experts are finetune() with ContinualConfig::scratch_every_stage.

#include "cider/continual/archive_replay.hpp"
#include "cider/continual/continual_method.hpp"
#include "cider/continual/ewc.hpp"
#include "cider/continual/teacher_distillation.hpp"

#include <memory>
#include <utility>

namespace cider::methods {

template <class T = float>
ContinualMethod<T> finetune() {
  return {};
}

// `loss` (empty: the config's DistillLoss) is a function of the DistillationBatch.
template <class T = float>
ContinualMethod<T> cider(TeacherDistillationConfig config = {}, typename TeacherDistillation<T>::Loss loss = {}) {
  ContinualMethod<T> m;
  m.retention = std::make_shared<TeacherDistillation<T>>(config, std::move(loss));
  return m;
}

template <class T = float>
ContinualMethod<T> replay(ArchiveReplayConfig config = {}) {
  ContinualMethod<T> m;
  m.replay = std::make_shared<ArchiveReplay>(config);
  return m;
}

template <class T = float>
ContinualMethod<T> ewc(EwcConfig config = {}) {
  ContinualMethod<T> m;
  m.regulariser = std::make_shared<EwcRegulariser<T>>(std::move(config));
  return m;
}

}  // namespace cider::methods
