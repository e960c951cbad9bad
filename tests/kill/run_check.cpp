// The kill test's checker of run directories (cider_continual's --out):
//   cider_run_check validate DIR   every file in DIR is whole: each checkpoint directory (learner,
//                                  archives, teacher cache) passes CheckpointReader's checks (sizes,
//                                  checksums, headers), each .json parses, each .svg is complete;
//                                  and the run can resume (at most one archive beyond its stages).
//   cider_run_check compare A B    A and B hold the same run: report.json and every checkpoint's
//                                  meta equal except wall-clock times, every tensor bit-identical.
// Names starting with '.' are the writers' temporaries (a crash can leave one); they are listed,
// not checked. Exit 0 when the check holds, 1 with the first problem on stderr otherwise.
#include "cider/data/checkpoint.hpp"

#include <algorithm>
#include <cstring>
#include <iostream>
#include <set>

namespace fs = std::filesystem;
using namespace cider;

namespace {

[[noreturn]] void fail(const std::string& what) {
  std::cerr << "cider_run_check: " << what << "\n";
  std::exit(1);
}

// `j` without wall-clock times (any key containing "wall"), which differ between runs.
json without_wall_times(json j) {
  if (j.is_object()) {
    json out = json::object();
    for (auto& [key, value] : j.items())
      if (key.find("wall") == std::string::npos) out[key] = without_wall_times(value);
    return out;
  }
  if (j.is_array())
    for (json& e : j) e = without_wall_times(e);
  return j;
}

bool is_checkpoint(const fs::path& dir) { return fs::exists(dir / "manifest.json"); }

// Checkpoint directories under `root` (not inside other checkpoints), relative, sorted.
std::set<std::string> checkpoints(const fs::path& root) {
  std::set<std::string> out;
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    if (it->path().filename().string().front() == '.') {
      it.disable_recursion_pending();
      continue;
    }
    if (it->is_directory() && is_checkpoint(it->path())) {
      out.insert(fs::relative(it->path(), root).string());
      it.disable_recursion_pending();
    }
  }
  return out;
}

void validate(const fs::path& root) {
  if (!fs::exists(root)) {
    std::cout << "nothing written yet\n";
    return;
  }
  if (!fs::is_directory(root)) fail(root.string() + " is not a directory");
  for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
    const fs::path& p = it->path();
    if (p.filename().string().front() == '.') {
      std::cout << "temporary left by an interrupted write: " << fs::relative(p, root).string() << "\n";
      it.disable_recursion_pending();
      continue;
    }
    try {
      if (it->is_directory() && is_checkpoint(p)) {
        const CheckpointReader r(p);  // checks every tensor file against the manifest
        it.disable_recursion_pending();
      } else if (p.extension() == ".json") {
        read_json_file(p);
      } else if (p.extension() == ".svg") {
        const std::vector<char> b = detail::read_binary_file(p);
        const std::string tail = "</svg>\n";
        if (b.size() < tail.size() || std::string(b.end() - std::ptrdiff_t(tail.size()), b.end()) != tail)
          fail(p.string() + ": the picture is cut short (no closing </svg>)");
      } else if (it->is_regular_file()) {
        fail(p.string() + ": a file the checker does not know");
      }
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }
  if (is_checkpoint(root / "learner")) {
    const CheckpointReader r(root / "learner");
    const std::size_t stages = r.meta().at("progress").at("stages").size();
    std::size_t archives = 0;
    for (const std::string& c : checkpoints(root)) archives += c.rfind("archives/", 0) == 0;
    if (archives > stages + 1)
      fail(root.string() + ": " + std::to_string(archives) + " archives for " + std::to_string(stages) + " completed stages");
  }
}

void compare_checkpoints(const fs::path& a, const fs::path& b, const std::string& name) {
  const CheckpointReader ra(a), rb(b);
  if (without_wall_times(ra.meta()) != without_wall_times(rb.meta())) fail(name + ": meta differs:\n" + ra.meta().dump() + "\n" + rb.meta().dump());
  std::vector<std::string> na = ra.names(), nb = rb.names();
  std::sort(na.begin(), na.end());
  std::sort(nb.begin(), nb.end());
  if (na != nb) fail(name + ": the tensors differ in names");
  for (const std::string& t : na) {
    const NpyArray &x = ra.tensor(t), &y = rb.tensor(t);
    if (x.dtype() != y.dtype() || x.shape() != y.shape() || std::memcmp(x.data(), y.data(), x.nbytes()) != 0)
      fail(name + ": tensor '" + t + "' differs");
  }
}

void compare(const fs::path& a, const fs::path& b) {
  const json ja = without_wall_times(read_json_file(a / "report.json")), jb = without_wall_times(read_json_file(b / "report.json"));
  if (ja != jb) fail("report.json differs:\n" + ja.dump() + "\n" + jb.dump());
  const std::set<std::string> ca = checkpoints(a), cb = checkpoints(b);
  if (ca != cb) fail("the run directories hold different checkpoints");
  for (const std::string& c : ca) compare_checkpoints(a / c, b / c, c);
  std::cout << "identical: report.json and " << ca.size() << " checkpoints\n";
}

}  // namespace

int main(int argc, char** argv) {
  const std::string usage = "usage: cider_run_check validate DIR | compare DIR_A DIR_B";
  if (argc == 3 && std::string(argv[1]) == "validate") {
    validate(argv[2]);
  } else if (argc == 4 && std::string(argv[1]) == "compare") {
    compare(argv[2], argv[3]);
  } else {
    std::cerr << usage << "\n";
    return 2;
  }
  return 0;
}
