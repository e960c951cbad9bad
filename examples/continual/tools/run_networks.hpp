#pragma once
// What the run-directory tools share: their `--flag value` command lines, the networks a
// `cider_continual run` directory was trained with (its report.json), its archives, and loading a
// learner checkpoint into those networks.

#include <cider/algo/actor_critic.hpp>
#include <cider/algo/config_json.hpp>
#include <cider/data/archive_store.hpp>
#include <cider/data/model_checkpoint.hpp>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace cider_tools {

// `--flag value` pairs of the command line, each flag one of `known`; --help prints `usage` and exits.
inline std::map<std::string, std::string> parse_flags(int argc, char** argv, const std::vector<std::string>& known, const char* usage) {
  std::map<std::string, std::string> flags;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << usage;
      std::exit(0);
    }
    if (std::find(known.begin(), known.end(), a) == known.end()) throw std::invalid_argument("unknown argument '" + a + "'");
    if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
    flags[a] = argv[++i];
  }
  return flags;
}

using Model = cider::ActorCritic<float>;

struct RunNetworks {
  cider::json config;  // the report's "config"
  cider::ActorCriticConfig model;
  cider::ArchiveStore store;

  explicit RunNetworks(const std::filesystem::path& run) : store(run / "archives") {
    config = cider::read_json_file(run / "report.json").at("config");
    cider::read_config(config.at("rlpd").at("model"), "config.rlpd.model", model);
    store.load();
    if (archives().empty()) throw std::invalid_argument(run.string() + ": no archives");
  }
  const std::vector<cider::Archive>& archives() const { return store.archives(); }
  Model make() const {
    const cider::ReplayBuffer& first = archives().front().transitions;
    return Model(first.spec(), first.action_dim(), model, 0);
  }
};

// Every parameter group of the checkpoint in `dir` (e.g. a run's learner/) into m.
inline void load_learner(Model& m, const std::string& dir) {
  const cider::CheckpointReader reader(dir);
  cider::CheckpointRestore restore(reader);
  stage_params(restore, m.store);
  restore.commit();
}

}  // namespace cider_tools
