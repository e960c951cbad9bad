// Hardening: every config field has a range checked when a config is parsed or validated, and
// errors name the field's JSON path and the file.
#include <doctest/doctest.h>

#include "../examples/continual/baseline_options.hpp"  // the driver's "ewc" and "offline" sections
#include "../examples/continual/run_config.hpp"        // the driver's configuration: the loop's and the parts'
#include "cider/continual/continual_config_json.hpp"
#include "test_util.hpp"

#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>

using namespace cider;
using test::contains;
using test::error_of;

namespace {

// The message of whatever std::exception f throws ("" if it throws nothing).
std::string any_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// The driver's configuration holds every field of the loop's ContinualConfig and of the parts' configs.
std::string continual_error(const json& j) {
  return any_error([&] { run_config_from_json(j, {}, "run.json"); });
}

// Each edit of a default C makes validate() throw naming the edit's field.
template <class C>
void check_validate_refuses(const std::vector<std::pair<const char*, std::function<void(C&)>>>& edits) {
  for (const auto& [field, edit] : edits) {
    CAPTURE(field);
    C c;
    edit(c);
    CHECK(contains(error_of<std::invalid_argument>([&] { c.validate(); }), field));
  }
}

// Calls f(path, leaf) for every field of j below the sections ("rlpd.model.num_masks", ...); the
// routing table is one field.
void for_each_leaf(const json& j, const std::string& path, const std::function<void(const std::string&, const json&)>& f) {
  for (const auto& item : j.items()) {
    const std::string p = path.empty() ? item.key() : path + "." + item.key();
    if (item.value().is_object() && item.key() != "routing") for_each_leaf(item.value(), p, f);
    else f(p, item.value());
  }
}

// A copy of j with the leaf at `path` ("a.b.c") replaced by v.
json with_leaf(json j, const std::string& path, const json& v) {
  json::json_pointer pointer("/" + [&] {
    std::string s = path;
    for (char& c : s)
      if (c == '.') c = '/';
    return s;
  }());
  j[pointer] = v;
  return j;
}

}  // namespace

TEST_CASE("config ranges: the reported cases are refused with the field's path and the file name") {
  const std::string ratio = continual_error(json{{"distill_ratio", 1e300}});
  CHECK(contains(ratio, "run.json"));
  CHECK(contains(ratio, "config.distill_ratio"));
  CHECK(contains(continual_error(json{{"rlpd", {{"lr", -1e-3}}}}), "config.rlpd.lr"));
  const std::string beta = continual_error(json{{"rlpd", {{"adam_beta1", 1.0}}}});
  CHECK(contains(beta, "run.json: config.rlpd.adam_beta1"));
  CHECK(contains(beta, "[0, 1)"));
  CHECK(contains(beta, "found 1"));
  CHECK(contains(continual_error(json{{"distill_lr", 0.0}}), "config.distill_lr"));
  CHECK(contains(continual_error(json{{"archive", {{"capacity", -5}}}}), "config.archive.capacity"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"num_masks", -2}}}}}}), "config.rlpd.model.num_masks"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"actor", {{"hidden", {64, 0}}}}}}}}}), "config.rlpd.model.actor.hidden[1]"));
  CHECK(contains(continual_error(json{{"trainer", {{"checkpoint_interval", 0}}}}), "config.trainer.checkpoint_interval"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"log_std_min", 3.0}}}}}}), "log_std_min"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"init_temperature", 0.0}}}}}}), "config.rlpd.model.init_temperature"));
}

TEST_CASE("config ranges: null is refused inside every section instead of meaning 'default'") {
  ContinualConfig base;
  base.rlpd.gamma = 0.5;
  const std::string gamma = any_error([&] { continual_config_from_json(json{{"rlpd", {{"gamma", nullptr}}}}, base, "run.json"); });
  CHECK(contains(gamma, "run.json: config.rlpd.gamma"));
  CHECK(contains(gamma, "null"));
  CHECK(contains(continual_error(json{{"trainer", {{"eval_episodes", nullptr}}}}), "config.trainer.eval_episodes"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"actor", nullptr}}}}}}), "config.rlpd.model.actor"));
  CHECK(contains(continual_error(json{{"rlpd", nullptr}}), "config.rlpd"));
  // Every field of the configuration, at every depth.
  for_each_leaf(to_json(RunConfig{}), "", [&](const std::string& path, const json&) {
    CAPTURE(path);
    const std::string e = continual_error(with_leaf(to_json(RunConfig{}), path, nullptr));
    CHECK(contains(e, "config." + path));
  });
}

TEST_CASE("config ranges: every numeric field has a finite range bounded on both sides") {
  const json defaults = to_json(RunConfig{});
  int numbers = 0;
  for_each_leaf(defaults, "", [&](const std::string& path, const json& leaf) {
    if (!leaf.is_number()) return;
    ++numbers;
    CAPTURE(path);
    for (const json& huge : {json(1e300), json(-1e300), json(std::int64_t(1) << 62), json(-(std::int64_t(1) << 62))}) {
      CAPTURE(huge.dump());
      CHECK(contains(continual_error(with_leaf(defaults, path, huge)), "config." + path));
    }
  });
  CHECK(numbers >= 38);  // the walk reached every section
  // A partial section keeps the other fields of the base.
  ContinualConfig base;
  base.rlpd.gamma = 0.5;
  const ContinualConfig c = continual_config_from_json(json{{"rlpd", {{"tau", 0.01}}}}, base);
  CHECK(c.rlpd.gamma == 0.5);
  CHECK(c.rlpd.tau == 0.01);
  CHECK(to_json(run_config_from_json(defaults, {})) == defaults);
  const json loop_defaults = to_json(ContinualConfig{});
  CHECK(to_json(continual_config_from_json(loop_defaults)) == loop_defaults);
}

TEST_CASE("config ranges: non-integer values of integer fields are refused, not truncated") {
  CHECK(contains(continual_error(json{{"distill_batch", 64.5}}), "config.distill_batch"));
  CHECK(contains(continual_error(json{{"rlpd", {{"model", {{"critic", {{"hidden", {64.7}}}}}}}}}), "config.rlpd.model.critic.hidden[0]"));
}

TEST_CASE("config ranges: validate() refuses NaN and infinity in every floating-point field set from code") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (double bad : {nan, inf, -inf}) {
    CAPTURE(bad);
    const std::vector<std::pair<const char*, std::function<void(ContinualConfig&)>>> edits = {
        {"gamma", [&](ContinualConfig& c) { c.rlpd.gamma = bad; }},
        {"tau", [&](ContinualConfig& c) { c.rlpd.tau = bad; }},
        {"lr", [&](ContinualConfig& c) { c.rlpd.adam.lr = bad; }},
        {"adam_beta2", [&](ContinualConfig& c) { c.rlpd.adam.beta2 = bad; }},
        {"adam_eps", [&](ContinualConfig& c) { c.rlpd.adam.eps = bad; }},
        {"target_entropy", [&](ContinualConfig& c) { c.rlpd.target_entropy = bad; }},
        {"log_std_max", [&](ContinualConfig& c) { c.rlpd.model.log_std_max = bad; }},
        {"init_temperature", [&](ContinualConfig& c) { c.rlpd.model.init_temperature = bad; }},
        {"success_threshold", [&](ContinualConfig& c) { c.trainer.success_threshold = bad; }},
    };
    check_validate_refuses(edits);
    check_validate_refuses<TeacherDistillationConfig>({
        {"distill_ratio", [&](TeacherDistillationConfig& c) { c.ratio = bad; }},
        {"distill_lr", [&](TeacherDistillationConfig& c) { c.adam.lr = bad; }},
        {"beta1", [&](TeacherDistillationConfig& c) { c.adam.beta1 = bad; }},
    });
    check_validate_refuses<RunConfig>({
        {"distill_ratio", [&](RunConfig& c) { c.distillation.ratio = bad; }},
        {"distill_adam", [&](RunConfig& c) { c.distillation.adam.eps = bad; }},
        {"eval_sets", [&](RunConfig& c) { c.loop.eval_sets = 0; }},
    });
  }
  AdamConfig adam;
  adam.beta1 = 1.0;
  ParamStore<float> store;
  store.add("a", "w", 2, 1);
  CHECK(contains(error_of<std::invalid_argument>([&] { Adam<float>(store, store.mask_of({"a"}), adam); }), "beta1"));
}

TEST_CASE("config ranges: a number that overflows a double keeps the file name") {
  const std::string e = any_error([] { parse_json(R"({"rlpd": {"gamma": 1e400}})", "run.json"); });
  CHECK(contains(e, "run.json"));
  CHECK(contains(e, "1e400"));
}

TEST_CASE("config ranges: the baselines' sections of the driver's config") {
  const auto error = [](json j) {
    return any_error([&] { take_baseline_options(j, BaselineOptions{}, "run.json"); });
  };
  CHECK(contains(error(json{{"ewc", {{"lambda", -1.0}}}}), "run.json: config.ewc.lambda"));
  CHECK(contains(error(json{{"ewc", {{"fisher_batch", 0}}}}), "config.ewc.fisher_batch"));
  CHECK(contains(error(json{{"offline", {{"td3bc", {{"policy_delay", 0}}}}}}), "config.offline.td3bc.policy_delay"));
  CHECK(contains(error(json{{"offline", {{"td3bc", {{"alpha", nullptr}}}}}}), "config.offline.td3bc.alpha"));
  CHECK(contains(error(json{{"offline", {{"rl_steps", 1e300}}}}), "config.offline.rl_steps"));
  json j{{"ewc", {{"lambda", 5.0}}}, {"offline", {{"td3bc", {{"alpha", 2.5}}}}}, {"distill", false}};
  const BaselineOptions o = take_baseline_options(j, BaselineOptions{}, "run.json");
  CHECK(o.ewc.lambda == 5.0);
  CHECK(o.offline.td3bc.alpha == 2.5);
  CHECK(o.offline.rl_steps == 256000);
  CHECK(j == json{{"distill", false}});
  CHECK(ewc_json(o) == json{{"lambda", 5.0}, {"fisher_minibatches", 1000}, {"fisher_batch", 256}});
  Td3BcConfig td3;
  td3.noise_clip = std::numeric_limits<double>::quiet_NaN();
  CHECK(contains(error_of<std::invalid_argument>([&] { td3.validate(); }), "noise_clip"));
}

TEST_CASE("config ranges: docs/reliability.md lists every field") {
  const char* source = std::getenv("CIDER_SOURCE_DIR");
  REQUIRE_MESSAGE(source, "CIDER_SOURCE_DIR is set by CTest");
  const std::vector<char> bytes = detail::read_binary_file(std::filesystem::path(source) / "docs" / "reliability.md");
  const std::string doc(bytes.begin(), bytes.end());
  const auto rows = detail::config_ranges(RunConfig{}, "config.");
  CHECK(rows.size() >= 50);
  for (const auto& [path, range] : rows) {
    const std::string row = "| `" + path + "` | " + (range.empty() ? "—" : range) + " |";
    CAPTURE(row);
    CHECK(contains(doc, row));
  }
}
