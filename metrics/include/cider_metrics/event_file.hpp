#pragma once
// TensorBoard event files: the record framing and the scalar events cider writes.
//
// A file is a sequence of records, each
//   uint64 length (little-endian) | uint32 masked CRC-32C of those 8 bytes | `length` bytes |
//   uint32 masked CRC-32C of those bytes
// and every record is a serialized Event message (metrics/proto/cider_tensorboard.proto): the
// first holds file_version "brain.Event:2", the others one Summary of scalar values each.
// Encoding and decoding go through protobuf (Debian's libprotobuf), in event_file.cpp only: this
// header does not include protobuf's.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace cider::metrics {

inline constexpr const char* kFileVersion = "brain.Event:2";

struct ScalarValue {
  std::string tag;
  float value = 0;
};

// The fields of an Event that cider writes and reads.
struct Event {
  double wall_time = 0;  // seconds since the Unix epoch
  std::int64_t step = 0;
  std::string file_version;         // set in a file's first record only
  std::vector<ScalarValue> values;  // the summary's scalars
};

// The Event's protobuf wire form.
std::string encode_event(const Event& e);
// An Event from its wire form; throws std::runtime_error when the bytes are not an Event or one
// of its summary values is not a scalar.
Event decode_event(std::string_view bytes);

// `payload` framed as one record (length, masked CRCs), appended to `out`.
void append_record(std::string& out, std::string_view payload);

// What a file holds: its whole records in order, up to the first that is cut short or fails a
// CRC. A writer killed mid-write leaves such a tail; everything before it is readable.
struct RecordScan {
  std::vector<std::string> records;       // the payloads
  std::vector<std::uint64_t> record_end;  // file offset just past each record
  std::uint64_t valid_bytes = 0;          // offset past the last whole record
  std::uint64_t file_bytes = 0;
  std::string stop_reason;                // why the scan stopped before file_bytes (empty: it did not)
};
RecordScan scan_records(std::string_view bytes);
RecordScan scan_record_file(const std::filesystem::path& file);

// A file appended to by one writer: opened (created if missing) and cut to its first
// `keep_bytes` bytes, then appended to. append() buffers; flush() writes the buffer out with
// write(2), so what was flushed survives the process being killed (a kill during a flush can
// leave a partial last record, which scan_records stops before). Errors throw
// std::runtime_error naming the file.
class AppendFile {
 public:
  AppendFile(std::filesystem::path file, std::uint64_t keep_bytes);
  AppendFile(const AppendFile&) = delete;
  AppendFile& operator=(const AppendFile&) = delete;
  ~AppendFile();
  void append(std::string_view bytes) { buffer_.append(bytes); }
  void flush();
  // flush(), then fsync: also survives a power cut.
  void sync();
  const std::filesystem::path& path() const { return file_; }

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  std::string buffer_;
};

}  // namespace cider::metrics
