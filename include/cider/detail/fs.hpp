#pragma once
// POSIX file helpers shared by JSON, .npy and checkpoint I/O: reads of regular files only, durable (fsync'd)
// and atomic (write a temporary, then rename) writes, unique temporary names. Every failure throws
// std::runtime_error naming the file and the OS error.

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace cider::detail {

[[noreturn]] inline void throw_os_error(const std::string& what, const std::filesystem::path& file, int err) {
  throw std::runtime_error(what + " '" + file.string() + "': " + std::generic_category().message(err));
}

// Owns a file descriptor; close() reports errors, the destructor closes silently.
class FileDescriptor {
 public:
  FileDescriptor(const std::filesystem::path& file, int flags, mode_t mode = 0644) : file_(file) {
    do fd_ = ::open(file.c_str(), flags | O_CLOEXEC, mode);
    while (fd_ < 0 && errno == EINTR);
    if (fd_ < 0) throw_os_error("cannot open", file, errno);
  }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  ~FileDescriptor() {
    if (fd_ >= 0) ::close(fd_);
  }
  int get() const { return fd_; }
  void sync() {
    if (::fsync(fd_) != 0 && errno != EINVAL) throw_os_error("cannot fsync", file_, errno);
  }
  void close() {
    const int fd = fd_;
    fd_ = -1;
    if (::close(fd) != 0 && errno != EINTR) throw_os_error("cannot close", file_, errno);
  }

 private:
  std::filesystem::path file_;
  int fd_ = -1;
};

// A regular file open for reading: the one way every loader reads a file. Opening never blocks
// (O_NONBLOCK), so a named pipe in the file's place is refused instead of waited on, like a
// device or a directory; size() comes from fstat, so a caller compares it with what it expects
// before reading (or allocating) anything.
class RegularFileReader {
 public:
  explicit RegularFileReader(const std::filesystem::path& file) : file_(file), fd_(file, O_RDONLY | O_NONBLOCK | O_NOCTTY) {
    struct stat st {};
    if (::fstat(fd_.get(), &st) != 0) throw_os_error("cannot stat", file, errno);
    if (!S_ISREG(st.st_mode)) throw std::runtime_error("'" + file.string() + "' is not a regular file (" + kind(st.st_mode) + ")");
    size_ = static_cast<std::size_t>(st.st_size);
  }

  std::size_t size() const { return size_; }

  // The first n bytes (n <= size()).
  std::vector<char> read(std::size_t n) const {
    std::vector<char> bytes(n);
    std::size_t done = 0;
    while (done < n) {
      const ssize_t got = ::pread(fd_.get(), bytes.data() + done, n - done, static_cast<off_t>(done));
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) throw_os_error("cannot read", file_, errno);
      if (got == 0) throw std::runtime_error("'" + file_.string() + "' shrank while being read");
      done += static_cast<std::size_t>(got);
    }
    return bytes;
  }
  std::vector<char> read_all() const { return read(size_); }

 private:
  static std::string kind(mode_t mode) {
    if (S_ISFIFO(mode)) return "a named pipe";
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISCHR(mode) || S_ISBLK(mode)) return "a device";
    if (S_ISSOCK(mode)) return "a socket";
    return "not a plain file";
  }

  std::filesystem::path file_;
  FileDescriptor fd_;
  std::size_t size_ = 0;
};

// The whole content of a regular file of at most max_bytes (see RegularFileReader).
inline std::vector<char> read_binary_file(const std::filesystem::path& file,
                                          std::size_t max_bytes = std::numeric_limits<std::size_t>::max()) {
  const RegularFileReader reader(file);
  if (reader.size() > max_bytes)
    throw std::runtime_error("'" + file.string() + "' has " + std::to_string(reader.size()) + " bytes, more than the " +
                             std::to_string(max_bytes) + " expected");
  return reader.read_all();
}

// Fault injection, for the tests of crashes and full disks. Every step of a durable write (each
// write(2) of a chunk's first half and of its rest, the fsync, the rename of an atomic write)
// first passes write_fault_point(file, step):
// - write_fault_hook(), if set, may return an errno value: the step then fails as if the OS had
//   returned it (ENOSPC: the disk is full), with the same error message;
// - the environment variable CIDER_TEST_CRASH_AT_WRITE_STEP=N makes the process kill itself with
//   SIGKILL at its N-th step, leaving that file half-written, as a power cut or `kill -9` would.
// Neither is set in normal use, and then a step costs one branch.
using WriteFaultHook = std::function<int(const std::filesystem::path& file, const char* step)>;
inline WriteFaultHook& write_fault_hook() {
  static WriteFaultHook hook;
  return hook;
}
// The crash half alone, for steps that cannot fail (removing a replaced copy).
inline void write_crash_point() {
  static const long long crash_at = [] {
    const char* v = std::getenv("CIDER_TEST_CRASH_AT_WRITE_STEP");
    return v ? std::atoll(v) : 0LL;
  }();
  static long long steps = 0;
  if (crash_at > 0 && ++steps == crash_at) ::kill(::getpid(), SIGKILL);
}
inline void write_fault_point(const std::filesystem::path& file, const char* step) {
  write_crash_point();
  if (const WriteFaultHook& hook = write_fault_hook())
    if (const int err = hook(file, step)) throw_os_error(std::string("cannot ") + step, file, err);
}

// Creates (or truncates) `file`, writes the chunks in order, fsyncs and closes it.
inline void write_file_durable(const std::filesystem::path& file, std::initializer_list<std::string_view> chunks) {
  FileDescriptor fd(file, O_WRONLY | O_CREAT | O_TRUNC);
  for (std::string_view chunk : chunks) {
    // Two pieces, so that a crash between them leaves a partial file (see write_fault_point).
    for (std::size_t piece = (chunk.size() + 1) / 2; !chunk.empty(); piece = chunk.size()) {
      write_fault_point(file, "write");
      const ssize_t n = ::write(fd.get(), chunk.data(), piece);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) throw_os_error("cannot write", file, errno);
      chunk.remove_prefix(static_cast<std::size_t>(n));
    }
  }
  write_fault_point(file, "fsync");
  fd.sync();
  fd.close();
}

inline void fsync_directory(const std::filesystem::path& dir) {
  FileDescriptor fd(dir.empty() ? std::filesystem::path(".") : dir, O_RDONLY | O_DIRECTORY);
  fd.sync();
}

// "<pid>-<16 hex digits>", distinct between processes and between calls.
inline std::string unique_suffix() {
  static thread_local std::mt19937_64 rng(std::random_device{}() ^ (std::uint64_t(::getpid()) << 32));
  char buf[48];
  std::snprintf(buf, sizeof buf, "%ld-%016llx", static_cast<long>(::getpid()), static_cast<unsigned long long>(rng()));
  return buf;
}

// Removes the temporaries a killed writer of `target` left beside it: siblings named
// ".<name>.tmp-<pid>-<hex>" or ".<name>.old-<pid>-<hex>" whose process no longer exists. A live
// process's temporaries (another writer, or a recycled pid) are left alone; removal errors are
// ignored, as the next writer retries. Returns how many were removed.
inline int remove_stale_temporaries(const std::filesystem::path& target) {
  const std::filesystem::path parent = target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
  const std::string name = "." + target.filename().string() + ".";
  std::error_code ec;
  std::filesystem::directory_iterator it(parent, ec), end;
  if (ec) return 0;
  std::vector<std::filesystem::path> stale;
  for (; it != end; it.increment(ec)) {
    if (ec) break;
    const std::string f = it->path().filename().string();
    if (f.compare(0, name.size(), name) != 0) continue;
    const std::string rest = f.substr(name.size());
    if (rest.compare(0, 4, "tmp-") != 0 && rest.compare(0, 4, "old-") != 0) continue;
    const std::size_t dash = rest.find('-', 4);
    if (dash == std::string::npos || dash == 4 || rest.size() != dash + 17) continue;
    const std::string pid_text = rest.substr(4, dash - 4);
    if (pid_text.find_first_not_of("0123456789") != std::string::npos || pid_text.size() > 9) continue;
    if (rest.find_first_not_of("0123456789abcdef", dash + 1) != std::string::npos) continue;
    const long pid = std::stol(pid_text);
    if (pid <= 0 || pid == long(::getpid()) || ::kill(pid_t(pid), 0) == 0 || errno != ESRCH) continue;
    stale.push_back(it->path());
  }
  int removed = 0;
  for (const std::filesystem::path& p : stale) {
    std::error_code ignored;
    if (std::filesystem::remove_all(p, ignored) > 0) ++removed;
  }
  return removed;
}

// Makes a new directory parent/<stem><unique suffix> and returns its path.
inline std::filesystem::path create_unique_directory(const std::filesystem::path& parent, const std::string& stem) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    const std::filesystem::path dir = parent / (stem + unique_suffix());
    if (::mkdir(dir.c_str(), 0755) == 0) return dir;
    if (errno != EEXIST) throw_os_error("cannot create directory", dir, errno);
  }
  throw std::runtime_error("cannot create a unique directory in '" + parent.string() + "'");
}

// Replaces `file` atomically: readers see the old or the new content, never a partial file.
inline void write_file_atomic(const std::filesystem::path& file, std::initializer_list<std::string_view> chunks) {
  remove_stale_temporaries(file);
  const std::filesystem::path tmp = file.parent_path() / ("." + file.filename().string() + ".tmp-" + unique_suffix());
  try {
    write_file_durable(tmp, chunks);
    write_fault_point(file, "rename");
    if (std::rename(tmp.c_str(), file.c_str()) != 0) throw_os_error("cannot rename '" + tmp.string() + "' to", file, errno);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
  fsync_directory(file.parent_path());
}

}  // namespace cider::detail
