#pragma once
// The fleet's wire primitives: the fixed 16-byte message header, a bounds-checked reader and a
// writer for little-endian fields and arrays, and the hash that guards parameter blobs.
// The message layouts built on them are in messages.hpp and documented in docs/fleet.md.
//
// Every read checks that the bytes are there before touching them; a failed check throws
// DecodeError naming the message kind and the field, and nothing is written to the caller's
// data structures before a whole message has been decoded.

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "cider's fleet layer writes little-endian fields by memcpy: a big-endian host needs byte swaps"
#endif

namespace cider::fleet {

inline constexpr std::uint32_t kMagic = 0x544C4643;  // the bytes "CFLT"
inline constexpr std::uint16_t kSchemaVersion = 2;
inline constexpr std::size_t kHeaderBytes = 16;

enum class Kind : std::uint16_t { hello = 1, ack = 2, transitions = 3, parameters = 4 };
enum class Dtype : std::uint8_t { none = 0, f32 = 1, f64 = 2, u8 = 3 };

inline const char* kind_name(std::uint16_t k) {
  switch (Kind(k)) {
    case Kind::hello: return "hello";
    case Kind::ack: return "ack";
    case Kind::transitions: return "transitions";
    case Kind::parameters: return "parameters";
  }
  return "unknown";
}
inline const char* dtype_name(std::uint8_t d) {
  switch (Dtype(d)) {
    case Dtype::none: return "none";
    case Dtype::f32: return "f32";
    case Dtype::f64: return "f64";
    case Dtype::u8: return "u8";
  }
  return "unknown";
}
inline std::size_t dtype_size(Dtype d) { return d == Dtype::f32 ? 4 : d == Dtype::f64 ? 8 : d == Dtype::u8 ? 1 : 0; }

template <class T>
constexpr Dtype dtype_of() {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "fleet parameters are float or double");
  return std::is_same_v<T, float> ? Dtype::f32 : Dtype::f64;
}

// A message that cannot be decoded; what() names the kind, the field and expected vs found.
class DecodeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Header {
  std::uint32_t magic = kMagic;
  std::uint16_t schema = kSchemaVersion;
  std::uint16_t kind = 0;
  std::uint8_t dtype = 0;
  std::uint8_t reserved8 = 0;
  std::uint16_t reserved16 = 0;
  std::uint32_t body_bytes = 0;  // bytes after the header: the message is exactly 16 + body_bytes long
};

// A 64-bit FNV-1a variant over 8-byte little-endian words (the tail zero-padded), with the
// length mixed in last: an integrity check of parameter blobs against truncation and corruption
// in transit, eight times faster than the byte-wise FNV-1a. Not a MAC: authenticity comes from
// CurveZMQ (docs/fleet.md).
inline std::uint64_t blob_hash(const void* data, std::size_t n) {
  constexpr std::uint64_t prime = 0x100000001b3ULL;
  std::uint64_t h = 0xcbf29ce484222325ULL;
  const auto* p = static_cast<const unsigned char*>(data);
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, p + i, 8);
    h = (h ^ w) * prime;
  }
  if (i < n) {
    std::uint64_t w = 0;
    std::memcpy(&w, p + i, n - i);
    h = (h ^ w) * prime;
  }
  h = (h ^ std::uint64_t(n)) * prime;
  return h ^ (h >> 29);
}

// Appends fields to a byte vector; finish() fills in the header's body size.
class Writer {
 public:
  Writer(Kind kind, Dtype dtype, std::vector<std::uint8_t>& out) : out_(out) {
    out_.clear();
    Header h;
    h.kind = std::uint16_t(kind);
    h.dtype = std::uint8_t(dtype);
    put(h.magic);
    put(h.schema);
    put(h.kind);
    put(h.dtype);
    put(h.reserved8);
    put(h.reserved16);
    put(h.body_bytes);
  }
  template <class V>
  void put(V v) {
    static_assert(std::is_trivially_copyable_v<V>);
    bytes(&v, sizeof v);
  }
  void bytes(const void* p, std::size_t n) {
    const std::size_t at = out_.size();
    out_.resize(at + n);
    if (n) std::memcpy(out_.data() + at, p, n);
  }
  void string(const std::string& s, std::size_t max_len) {
    if (s.size() > max_len) throw std::invalid_argument("fleet: string '" + s.substr(0, 40) + "' is longer than " + std::to_string(max_len));
    put(std::uint16_t(s.size()));
    bytes(s.data(), s.size());
  }
  // Completes the message; throws if it does not fit the header's 32-bit size.
  void finish() {
    const std::size_t body = out_.size() - kHeaderBytes;
    if (body > std::numeric_limits<std::uint32_t>::max()) throw std::length_error("fleet: message body exceeds 4 GiB");
    const auto b = std::uint32_t(body);
    std::memcpy(out_.data() + 12, &b, 4);
  }

 private:
  std::vector<std::uint8_t>& out_;
};

// Reads fields from a received message; every read is bounds-checked.
class Reader {
 public:
  Reader(const void* data, std::size_t size, const char* kind) : p_(static_cast<const std::uint8_t*>(data)), n_(size), kind_(kind) {}

  template <class V>
  V get(const char* field) {
    static_assert(std::is_trivially_copyable_v<V>);
    need(sizeof(V), field);
    V v;
    std::memcpy(&v, p_ + at_, sizeof v);
    at_ += sizeof v;
    return v;
  }
  // A pointer to `count` elements of `elem` bytes each, checked for overflow and presence.
  const std::uint8_t* array(std::uint64_t count, std::size_t elem, const char* field) {
    if (elem && count > (std::numeric_limits<std::size_t>::max)() / elem)
      fail(std::string(field) + ": " + std::to_string(count) + " elements overflow the size");
    const std::size_t n = std::size_t(count) * elem;
    need(n, field);
    const std::uint8_t* p = p_ + at_;
    at_ += n;
    return p;
  }
  std::string string(std::size_t max_len, const char* field) {
    const auto len = get<std::uint16_t>(field);
    if (len > max_len) fail(std::string(field) + ": length " + std::to_string(len) + " exceeds " + std::to_string(max_len));
    const std::uint8_t* p = array(len, 1, field);
    return std::string(reinterpret_cast<const char*>(p), len);
  }
  // A field whose value must lie in [lo, hi].
  template <class V>
  V ranged(const char* field, std::uint64_t lo, std::uint64_t hi) {
    const V v = get<V>(field);
    if (std::uint64_t(v) < lo || std::uint64_t(v) > hi)
      fail(std::string(field) + ": expected a value in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], found " +
           std::to_string(std::uint64_t(v)));
    return v;
  }
  void zero(std::uint32_t v, const char* field) {
    if (v != 0) fail(std::string(field) + ": reserved, expected 0, found " + std::to_string(v));
  }
  // Every byte consumed: trailing bytes are an error too.
  void end() {
    if (at_ != n_) fail(std::to_string(n_ - at_) + " trailing bytes after the last field");
  }
  std::size_t remaining() const { return n_ - at_; }
  [[noreturn]] void fail(const std::string& what) const {
    throw DecodeError(std::string("fleet ") + kind_ + " message: " + what);
  }

 private:
  void need(std::size_t n, const char* field) const {
    if (n > n_ - at_)
      fail(std::string(field) + ": needs " + std::to_string(n) + " bytes at offset " + std::to_string(at_) + ", only " +
           std::to_string(n_ - at_) + " left (truncated message)");
  }
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t at_ = 0;
  const char* kind_;
};

// Reads and checks the header of a whole received message (magic, schema, reserved fields, size;
// the caller checks kind and dtype) and returns it; the reader is left at the start of the body.
inline Header read_header(Reader& r, std::size_t total_size) {
  Header h;
  h.magic = r.get<std::uint32_t>("header.magic");
  if (h.magic != kMagic) {
    char buf[80];
    std::snprintf(buf, sizeof buf, "header.magic: expected 0x%08x (\"CFLT\"), found 0x%08x", unsigned(kMagic), unsigned(h.magic));
    r.fail(buf);
  }
  h.schema = r.get<std::uint16_t>("header.schema");
  if (h.schema != kSchemaVersion)
    r.fail("header.schema: this build speaks schema " + std::to_string(kSchemaVersion) + ", the message has schema " +
           std::to_string(h.schema));
  h.kind = r.get<std::uint16_t>("header.kind");
  h.dtype = r.get<std::uint8_t>("header.dtype");
  h.reserved8 = r.get<std::uint8_t>("header.reserved8");
  r.zero(h.reserved8, "header.reserved8");
  h.reserved16 = r.get<std::uint16_t>("header.reserved16");
  r.zero(h.reserved16, "header.reserved16");
  h.body_bytes = r.get<std::uint32_t>("header.body_bytes");
  if (std::uint64_t(h.body_bytes) + kHeaderBytes != total_size)
    r.fail("header.body_bytes: says " + std::to_string(h.body_bytes) + " body bytes, the message has " +
           std::to_string(total_size < kHeaderBytes ? 0 : total_size - kHeaderBytes));
  return h;
}

// The kind of a message after checking magic, schema, reserved fields and size; throws DecodeError.
inline Kind peek_kind(const void* data, std::size_t size) {
  Reader r(data, size, "received");
  const Header h = read_header(r, size);
  if (h.kind < std::uint16_t(Kind::hello) || h.kind > std::uint16_t(Kind::parameters))
    r.fail("header.kind: unknown kind " + std::to_string(h.kind));
  return Kind(h.kind);
}

}  // namespace cider::fleet
