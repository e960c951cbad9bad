#pragma once
// Helpers shared by the tests: temporary directories, error capture, byte edits, python checks,
// and seeded random matrices.

#include <doctest/doctest.h>

#include "cider/detail/fs.hpp"

#include <Eigen/Core>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

namespace cider::test {

namespace fs = std::filesystem;

// A fresh directory <stem><unique suffix> under $CIDER_BINARY_DIR/test-tmp (set by CTest) or the
// system's temporary directory; removed with its content on destruction.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& stem) {
    const char* bin = std::getenv("CIDER_BINARY_DIR");
    const fs::path root = bin ? fs::path(bin) / "test-tmp" : fs::temp_directory_path();
    fs::create_directories(root);
    path = detail::create_unique_directory(root, stem);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path, ignored);
  }
  fs::path operator/(const std::string& name) const { return path / name; }
  std::set<std::string> entries() const {
    std::set<std::string> names;
    for (const auto& e : fs::directory_iterator(path)) names.insert(e.path().filename().string());
    return names;
  }
};

// The message of the E that f throws; other exceptions propagate (and fail the test).
template <class E>
std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  }
  return "(no exception of the expected type thrown)";
}

inline bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

// The message of the std::invalid_argument that f throws ("" if none).
template <class F>
std::string invalid_argument_message(F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// Checks that `message` is not empty and contains every one of `parts`.
inline void expect_message(const std::string& message, std::initializer_list<const char*> parts) {
  INFO(message);
  CHECK(!message.empty());
  for (const char* p : parts) CHECK(contains(message, p));
}

inline void write_bytes(const fs::path& file, const std::vector<char>& bytes) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  REQUIRE(out.good());
}

inline void edit_bytes(const fs::path& file, const std::function<void(std::vector<char>&)>& edit) {
  std::vector<char> bytes = detail::read_binary_file(file);
  edit(bytes);
  write_bytes(file, bytes);
}

inline constexpr const char* kNeedsNumpy = "needs /usr/bin/python3 with numpy (Debian: apt install python3-numpy)";

// Runs `script` (saved as dir/check.py) with /usr/bin/python3 and sys.argv[1] = `arg`; its stdout
// goes to `out` if given. Returns std::system's status (0 on success).
inline int run_python(const TempDir& dir, const std::string& script, const fs::path& arg, const fs::path& out = {}) {
  const fs::path file = dir / "check.py";
  std::ofstream(file) << script;
  std::string command = "/usr/bin/python3 '" + file.string() + "' '" + arg.string() + "'";
  if (!out.empty()) command += " > '" + out.string() + "'";
  return std::system(command.c_str());
}

// A rows x cols matrix of uniform draws in [lo, hi), the same for the same seed.
inline Eigen::MatrixXd random_matrix(Eigen::Index rows, Eigen::Index cols, unsigned seed, double lo = -1, double hi = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m(i) = u(rng);
  return m;
}

}  // namespace cider::test
