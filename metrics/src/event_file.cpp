#include "cider_metrics/event_file.hpp"

#include "cider_metrics/crc32c.hpp"
#include "cider_tensorboard.pb.h"

#include "cider/detail/fs.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <stdexcept>

namespace cider::metrics {

std::string encode_event(const Event& e) {
  tensorboard::Event pb;
  pb.set_wall_time(e.wall_time);
  pb.set_step(e.step);
  if (!e.file_version.empty()) {
    pb.set_file_version(e.file_version);
  } else {
    tensorboard::Summary* summary = pb.mutable_summary();
    for (const ScalarValue& v : e.values) {
      tensorboard::Summary::Value* value = summary->add_value();
      value->set_tag(v.tag);
      value->set_simple_value(v.value);
    }
  }
  std::string out;
  if (!pb.SerializeToString(&out)) throw std::runtime_error("encode_event: protobuf could not serialize the event");
  return out;
}

Event decode_event(std::string_view bytes) {
  tensorboard::Event pb;
  if (!pb.ParseFromArray(bytes.data(), int(bytes.size()))) throw std::runtime_error("decode_event: the bytes are not an Event message");
  Event e;
  e.wall_time = pb.wall_time();
  e.step = pb.step();
  if (pb.has_file_version()) e.file_version = pb.file_version();
  if (pb.has_summary()) {
    for (const tensorboard::Summary::Value& v : pb.summary().value()) {
      if (!v.has_simple_value()) throw std::runtime_error("decode_event: summary value '" + v.tag() + "' is not a scalar");
      e.values.push_back({v.tag(), v.simple_value()});
    }
  }
  return e;
}

namespace {

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(char((v >> (8 * i)) & 0xFFu));
}
void put_u64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(char((v >> (8 * i)) & 0xFFu));
}
std::uint64_t get_le(std::string_view bytes, std::size_t at, int n) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v |= std::uint64_t(static_cast<unsigned char>(bytes[at + std::size_t(i)])) << (8 * i);
  return v;
}

}  // namespace

void append_record(std::string& out, std::string_view payload) {
  std::string length;
  put_u64(length, payload.size());
  out += length;
  put_u32(out, masked_crc32c(length.data(), length.size()));
  out.append(payload.data(), payload.size());
  put_u32(out, masked_crc32c(payload.data(), payload.size()));
}

RecordScan scan_records(std::string_view bytes) {
  RecordScan scan;
  scan.file_bytes = bytes.size();
  std::size_t at = 0;
  while (at < bytes.size()) {
    const std::size_t left = bytes.size() - at;
    if (left < 12) {
      scan.stop_reason = "a record header cut short at offset " + std::to_string(at);
      break;
    }
    const std::uint64_t length = get_le(bytes, at, 8);
    if (std::uint32_t(get_le(bytes, at + 8, 4)) != masked_crc32c(bytes.data() + at, 8)) {
      scan.stop_reason = "the length CRC of the record at offset " + std::to_string(at) + " does not match";
      break;
    }
    if (length > left - 12 || left - 12 - length < 4) {
      scan.stop_reason = "the record at offset " + std::to_string(at) + " is cut short (" + std::to_string(length) + " bytes announced)";
      break;
    }
    const std::string_view payload = bytes.substr(at + 12, std::size_t(length));
    if (std::uint32_t(get_le(bytes, at + 12 + std::size_t(length), 4)) != masked_crc32c(payload.data(), payload.size())) {
      scan.stop_reason = "the data CRC of the record at offset " + std::to_string(at) + " does not match";
      break;
    }
    at += 12 + std::size_t(length) + 4;
    scan.records.emplace_back(payload);
    scan.record_end.push_back(at);
    scan.valid_bytes = at;
  }
  return scan;
}

RecordScan scan_record_file(const std::filesystem::path& file) {
  const std::vector<char> bytes = cider::detail::read_binary_file(file);
  return scan_records(std::string_view(bytes.data(), bytes.size()));
}

AppendFile::AppendFile(std::filesystem::path file, std::uint64_t keep_bytes) : file_(std::move(file)) {
  do fd_ = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  while (fd_ < 0 && errno == EINTR);
  if (fd_ < 0) cider::detail::throw_os_error("cannot open", file_, errno);
  struct stat st {};
  if (::fstat(fd_, &st) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    cider::detail::throw_os_error("cannot stat", file_, err);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("cannot append to '" + file_.string() + "': not a regular file");
  }
  if (std::uint64_t(st.st_size) > keep_bytes && ::ftruncate(fd_, off_t(keep_bytes)) != 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    cider::detail::throw_os_error("cannot truncate", file_, err);
  }
  if (::lseek(fd_, 0, SEEK_END) < 0) {
    const int err = errno;
    ::close(fd_);
    fd_ = -1;
    cider::detail::throw_os_error("cannot seek in", file_, err);
  }
}

AppendFile::~AppendFile() {
  if (fd_ < 0) return;
  try {
    flush();
  } catch (...) {
    // a destructor does not throw: what was not flushed is lost, as in a kill
  }
  ::close(fd_);
}

void AppendFile::flush() {
  // In two pieces, each after a fault point (cider/detail/fs.hpp), so that the crash tests can
  // stop the process with half a record written.
  std::string_view rest = buffer_;
  for (std::size_t piece = (rest.size() + 1) / 2; !rest.empty(); piece = rest.size()) {
    cider::detail::write_fault_point(file_, "write");
    const ssize_t n = ::write(fd_, rest.data(), piece);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      buffer_.erase(0, buffer_.size() - rest.size());
      cider::detail::throw_os_error("cannot write", file_, err);
    }
    rest.remove_prefix(std::size_t(n));
  }
  buffer_.clear();
}

void AppendFile::sync() {
  flush();
  cider::detail::write_fault_point(file_, "fsync");
  if (::fsync(fd_) != 0 && errno != EINVAL) cider::detail::throw_os_error("cannot fsync", file_, errno);
}

}  // namespace cider::metrics
