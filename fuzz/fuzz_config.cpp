// libFuzzer harness: JSON configuration files through the readers the driver uses
// (read_json_file, continual_config_from_json, read_config of the retention part's config) and the
// section and router readers. An accepted
// config must validate and must survive to_json and a re-read unchanged.
#include "cider/continual/continual_config_json.hpp"
#include "cider/continual/teacher_distillation.hpp"
#include "fuzz_input.hpp"

using namespace cider;
namespace fs = std::filesystem;

namespace {

template <class Read, class Write>
void check_round_trip(const json& j, Read&& read, Write&& write, const char* what) {
  const auto config = read(j);
  const json once = write(config);
  const json twice = write(read(once));
  if (once != twice) fuzz::finding(std::string(what) + ": an accepted config changed through to_json and a re-read:\n" + once.dump() + "\n" + twice.dump());
}

template <class F>
void refusals_allowed(F&& f) {
  try {
    f();
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path file = fuzz::scratch_root() / "config.json";
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  }
  json j;
  try {
    j = read_json_file(file);
  } catch (const std::runtime_error&) {
    return 0;
  }
  refusals_allowed([&] {
    check_round_trip(
        j,
        [](const json& in) {
          ContinualConfig c = continual_config_from_json(in, ContinualConfig{}, "config.json");
          c.validate();
          return c;
        },
        [](const ContinualConfig& c) { return to_json(c); }, "ContinualConfig");
  });
  refusals_allowed([&] {
    check_round_trip(
        j,
        [](const json& in) {
          TeacherDistillationConfig c;
          read_config(in, "config.json: config", c);
          c.validate();
          return c;
        },
        [](const TeacherDistillationConfig& c) { return write_fields(c); }, "TeacherDistillationConfig");
  });
  refusals_allowed([&] {
    check_round_trip(j, [](const json& in) { return rlpd_config_from_json(in, "config.json: rlpd"); },
                     [](const RlpdConfig& c) { return to_json(c); }, "RlpdConfig");
  });
  refusals_allowed([&] {
    check_round_trip(j, [](const json& in) { return trainer_config_from_json(in, "config.json: trainer"); },
                     [](const TrainerConfig& c) { return to_json(c); }, "TrainerConfig");
  });
  refusals_allowed([&] {
    check_round_trip(j, [](const json& in) { return router_from_json(in); }, [](const GradientRouter& r) { return router_to_json(r); },
                     "GradientRouter");
  });
  return 0;
}
