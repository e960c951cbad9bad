// Whether a learner's critics overrate its own policy on each task's stored data.
//
//   cider_critic_check --run DIR [--learner LEARNER_DIR]
//
// --run is a `cider_continual run` directory (its report.json gives the networks and gamma, its
// archives/ the data); --learner a checkpoint of that run's networks (default DIR/learner, the
// learner after the last completed stage). For every archive it prints the stored episodes'
// mean discounted return, the critics' mean min-Q of the stored actions and of the policy's
// deterministic actions in the same states, how often the policy's action is rated higher, and
// how far the two actions are apart. A task the policy fails on whose stored actions the critics
// rate below the policy's is one where the actor follows an extrapolation error.

#include "run_networks.hpp"

#include <cider/algo/critic_check.hpp>

#include <cstdio>
#include <cstdlib>
#include <iostream>

namespace {

const char* kUsage =
    "usage: cider_critic_check --run DIR [--learner LEARNER_DIR]\n"
    "  --run DIR              a `cider_continual run` directory (report.json, archives/)\n"
    "  --learner LEARNER_DIR  the learner checkpoint whose critics and policy are checked (default DIR/learner)\n";

struct Options {
  std::string run, learner;
};

Options parse(int argc, char** argv) {
  auto flags = cider_tools::parse_flags(argc, argv, {"--run", "--learner"}, kUsage);
  Options o{flags["--run"], flags["--learner"]};
  if (o.run.empty()) throw std::invalid_argument("--run is required");
  if (o.learner.empty()) o.learner = (std::filesystem::path(o.run) / "learner").string();
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = parse(argc, argv);
    const cider_tools::RunNetworks run(o.run);
    const double gamma = run.config.at("rlpd").at("gamma").get<double>();
    cider_tools::Model model = run.make();
    cider_tools::load_learner(model, o.learner);

    std::printf("%-22s %6s %9s %8s %8s %8s %9s %8s\n", "archive", "steps", "operator", "return", "Q data", "Q policy",
                "policy >", "|a - a'|");
    for (const cider::Archive& a : run.archives()) {
      const cider::ReplayBuffer& b = a.transitions;
      const cider::CriticCheck c = cider::check_critic(model, b);
      const double operator_share = b.empty() ? 0.0 : double(b.intervened().head(b.size()).count()) / double(b.size());
      // a reservoir subset is not in episode order, so it has no returns to show
      const bool whole = a.source_transitions == b.size();
      char ret[16] = "-";
      if (whole && !b.empty()) std::snprintf(ret, sizeof ret, "%.3f", cider::discounted_returns(b, gamma).mean());
      std::printf("%-22s %6lld %8.1f%% %8s %8.3f %8.3f %8.1f%% %8.3f\n", a.task.c_str(), static_cast<long long>(b.size()),
                  100 * operator_share, ret, c.q_stored, c.q_policy, 100 * c.policy_preferred, c.action_distance);
    }
    std::printf("Over each archive's transitions: operator = share of the operator's actions; return = mean discounted\n"
                "return of the stored episodes from each step (gamma %.3g; '-' for a subset); Q data / Q policy = mean\n"
                "min over critics of Q(s, stored action) / Q(s, policy's mean action); policy > = share of states where\n"
                "the policy's action has the higher Q; |a - a'| = mean distance between the two actions.\n",
                gamma);
  } catch (const std::exception& e) {
    std::cerr << "cider_critic_check: " << e.what() << "\n" << kUsage;
    return 1;
  }
  return 0;
}
