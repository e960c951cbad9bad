#pragma once
// What the continual stage loop itself needs, whatever the method: the learner's, the trainer's
// and the archives' configs, which stages restart from scratch, and the evaluation protocol of
// the success matrix. A method's own settings are its parts' configs (methods.hpp).

#include "cider/algo/online_trainer.hpp"
#include "cider/algo/rlpd.hpp"
#include "cider/data/archive_store.hpp"

#include <string>

namespace cider {

struct ContinualConfig {
  RlpdConfig rlpd;
  TrainerConfig trainer;
  ArchiveConfig archive;
  int scratch_stage = -1;            // stage (0-based) whose policy starts from scratch; -1: always continue
  bool scratch_every_stage = false;  // independent single-task learners (experts from scratch)
  int eval_sets = 5;
  int eval_episodes = 20;  // per set

  template <class Self, class Visit>
  static void fields(Self& c, Visit& v) {
    v.section("rlpd", c.rlpd);
    v.section("trainer", c.trainer);
    v.section("archive", c.archive);
    v.number("scratch_stage", c.scratch_stage, Range::closed(-1, kMaxEpisodes));
    v.value("scratch_every_stage", c.scratch_every_stage);
    v.number("eval_sets", c.eval_sets, Range::closed(1, 1000));
    v.number("eval_episodes", c.eval_episodes, Range::closed(1, kMaxEpisodes));
  }
  void validate(const std::string& where = "ContinualConfig") const { check_config(*this, where); }
};

}  // namespace cider
