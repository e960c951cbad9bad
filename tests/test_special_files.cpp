// Hardening: every loader refuses a named pipe (or another non-regular file) in place of a file
// at once instead of blocking, and compares a file's size with the manifest before reading it.
#include <doctest/doctest.h>

#include "cider/data/archive_store.hpp"
#include "cider/data/checkpoint.hpp"
#include "test_util.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>

namespace fs = std::filesystem;
using namespace cider;
using test::contains;

namespace {

// Replaces `file` by a named pipe.
void make_fifo(const fs::path& file) {
  fs::remove(file);
  REQUIRE(::mkfifo(file.c_str(), 0644) == 0);
}

// Runs `load` (which must throw) and returns its message and how long it took. A loader that
// blocks in open() on the pipe is released after 3 s by a writer that opens and closes it, so a
// regression fails the time check instead of hanging the suite.
std::pair<std::string, double> timed_error(const fs::path& fifo, const std::function<void()>& load) {
  std::atomic<bool> done{false};
  std::thread release([&] {
    for (int i = 0; i < 60 && !done; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (done) return;
    const int fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
    if (fd >= 0) ::close(fd);
  });
  const auto start = std::chrono::steady_clock::now();
  const std::string e = test::error_of<std::runtime_error>(load);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  done = true;
  release.join();
  return {e, seconds};
}

fs::path saved_checkpoint(const test::TempDir& dir) {
  CheckpointWriter w(dir / "ckpt");
  const std::vector<float> values{1, 2, 3};
  w.add("x", Shape{3}, values.data());
  w.commit();
  return dir / "ckpt";
}

std::string file_of(const fs::path& ckpt, const std::string& tensor) {
  const json manifest = read_json_file(ckpt / "manifest.json");
  for (const json& t : manifest.at("tensors"))
    if (t.at("name") == tensor) return t.at("file").get<std::string>();
  FAIL("no tensor " << tensor);
  return {};
}

}  // namespace

TEST_CASE("special files: a named pipe in place of manifest.json, a tensor or a .npy is refused at once") {
  test::TempDir dir("cider_fifo");
  const fs::path ckpt = saved_checkpoint(dir);
  const fs::path tensor = ckpt / file_of(ckpt, "x");
  make_fifo(tensor);
  auto [e, seconds] = timed_error(tensor, [&] { CheckpointReader r(ckpt); });
  CHECK(contains(e, "is not a regular file (a named pipe)"));
  CHECK(contains(e, tensor.filename().string()));
  CHECK(seconds < 1.0);

  make_fifo(ckpt / "manifest.json");
  std::tie(e, seconds) = timed_error(ckpt / "manifest.json", [&] { CheckpointReader r(ckpt); });
  CHECK(contains(e, "manifest.json"));
  CHECK(contains(e, "named pipe"));
  CHECK(seconds < 1.0);
  std::tie(e, seconds) = timed_error(ckpt / "manifest.json", [&] { load_archive(ckpt); });
  CHECK(contains(e, "named pipe"));
  CHECK(seconds < 1.0);
  std::tie(e, seconds) = timed_error(ckpt / "manifest.json", [&] { read_json_file(ckpt / "manifest.json"); });
  CHECK(contains(e, "named pipe"));
  CHECK(seconds < 1.0);

  const fs::path npy = dir / "a.npy";
  make_fifo(npy);
  std::tie(e, seconds) = timed_error(npy, [&] { read_npy(npy); });
  CHECK(contains(e, "a.npy"));
  CHECK(contains(e, "named pipe"));
  CHECK(seconds < 1.0);
  // A device and a directory are refused too.
  CHECK(contains(test::error_of<std::runtime_error>([] { read_npy("/dev/zero"); }), "a device"));
  CHECK(contains(test::error_of<std::runtime_error>([&] { read_npy(dir.path); }), "not a regular file"));
}

TEST_CASE("special files: a huge sparse file is refused by its size before it is read") {
  test::TempDir dir("cider_sparse");
  const fs::path ckpt = saved_checkpoint(dir);
  const fs::path tensor = ckpt / file_of(ckpt, "x");
  const std::uintmax_t huge = std::uintmax_t(1) << 40;  // 1 TiB, no blocks on disk
  fs::resize_file(tensor, huge);
  const auto start = std::chrono::steady_clock::now();
  const std::string e = test::error_of<CheckpointError>([&] { CheckpointReader r(ckpt); });
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 1.0);
  CHECK(contains(e, "size: expected"));
  CHECK(contains(e, "found " + std::to_string(huge)));

  // A standalone .npy: its header is compared with the file's size before the data is read.
  const fs::path npy = dir / "b.npy";
  const std::vector<float> values{1, 2, 3};
  write_npy(npy, Shape{3}, values.data());
  fs::resize_file(npy, huge);
  const std::string npy_error = test::error_of<NpyError>([&] { read_npy(npy); });
  CHECK(contains(npy_error, "file length"));
  CHECK(contains(npy_error, "trailing bytes"));
  CHECK(fs::file_size(npy) == huge);
}
