// Where a student's drift from its teacher comes from: the shared encoder or the actor.
//
//   cider_drift_sources --run DIR --teacher LEARNER_DIR --student LEARNER_DIR
//
// --run is a `cider_continual run` directory (its report.json gives the networks, its archives/
// the states). --teacher and --student are learner checkpoints of that run's networks, e.g. a copy
// of DIR/learner taken after stage k and DIR/learner after stage k + 1. For every archive it prints
// the mean KL(policy || teacher) over the archive's states for the student, for the student with
// the teacher's encoder, and for the teacher with the student's encoder: if swapping the encoder
// back removes most of the drift, the representation moved under the actor; if not, the actor did.

#include "run_networks.hpp"

#include <cider/algo/teacher_cache.hpp>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>

namespace {

const char* kUsage =
    "usage: cider_drift_sources --run DIR --teacher LEARNER_DIR --student LEARNER_DIR\n"
    "  --run DIR              a `cider_continual run` directory (report.json, archives/)\n"
    "  --teacher LEARNER_DIR  the learner checkpoint the drift is measured from\n"
    "  --student LEARNER_DIR  the learner checkpoint whose drift is decomposed\n";

struct Options {
  std::string run, teacher, student;
};

Options parse(int argc, char** argv) {
  auto flags = cider_tools::parse_flags(argc, argv, {"--run", "--teacher", "--student"}, kUsage);
  const Options o{flags["--run"], flags["--teacher"], flags["--student"]};
  if (o.run.empty() || o.teacher.empty() || o.student.empty()) throw std::invalid_argument("--run, --teacher and --student are required");
  return o;
}

using cider_tools::Model;
using cider_tools::load_learner;

// `to`'s parameters of group `name` become `from`'s.
void copy_group(const Model& from, Model& to, const std::string& name) {
  to.store.values(to.store.require_group(name)) = from.store.values(from.store.require_group(name));
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    const cider_tools::RunNetworks run(o.run);
    const std::vector<cider::Archive>& archives = run.archives();
    Model teacher = run.make(), student = run.make(), student_teacher_encoder = run.make(), teacher_student_encoder = run.make();
    load_learner(teacher, o.teacher);
    load_learner(student, o.student);
    load_learner(student_teacher_encoder, o.student);
    copy_group(teacher, student_teacher_encoder, cider::groups::encoder);
    load_learner(teacher_student_encoder, o.teacher);
    copy_group(student, teacher_student_encoder, cider::groups::encoder);

    cider::TeacherCache<float> cache;
    cache.build(teacher.encoder, teacher.policy, teacher.store, archives, 0);
    auto drift = [&](const Model& m) { return cache.drift(m.encoder, m.policy, m.store, archives); };
    const std::vector<double> all = drift(student), actor_only = drift(student_teacher_encoder), encoder_only = drift(teacher_student_encoder);

    std::printf("%-28s %8s %8s %8s %8s\n", "archive (states)", "student", "actor", "encoder", "teacher");
    std::printf("%-28s %8s %8s %8s %8s\n", "", "", "moved", "moved", "itself");
    const std::vector<double> zero = drift(teacher);
    for (std::size_t i = 0; i < archives.size(); ++i)
      std::printf("%-22s %5lld %8.3f %8.3f %8.3f %8.3f\n", archives[i].task.c_str(), static_cast<long long>(archives[i].transitions.size()), all[i],
                  actor_only[i], encoder_only[i], zero[i]);
    std::printf("KL(policy || teacher), nats, mean over each archive's states. actor moved: the student's actor on the\n"
                "teacher's encoder; encoder moved: the teacher's actor on the student's encoder.\n");
  } catch (const std::exception& e) {
    std::cerr << "cider_drift_sources: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
