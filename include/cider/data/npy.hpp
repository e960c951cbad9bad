#pragma once
// NumPy .npy files: written as format 1.0, read as 1.0, 2.0 or 3.0; C order, little-endian;
// dtypes float32, float64, uint8, int32, int64 and bool. A read validates everything (magic,
// version, header dictionary, dtype, fortran_order, shape, file length, bool bytes) and every
// failure throws NpyError naming the file and what was expected vs found; a truncated or corrupt
// file never reads out of bounds.
//
// Layout: cider matrices are features x batch, column-major. A column-major D x B matrix has the
// same bytes as a C-order array of shape (B, D), so the matrix helpers use shape (cols, rows).

#include "cider/detail/fs.hpp"

#include <Eigen/Core>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "cider's .npy I/O assumes a little-endian host"
#endif

namespace cider {

class NpyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class DType { float32, float64, uint8, int32, int64, boolean };

using Shape = std::vector<std::size_t>;

namespace detail {

struct DTypeInfo {
  const char* name;   // numpy's name, accepted by np.dtype()
  const char* descr;  // as written in .npy headers
  std::size_t size;
};

inline const DTypeInfo& dtype_info(DType t) {
  static constexpr DTypeInfo table[] = {{"float32", "<f4", 4}, {"float64", "<f8", 8}, {"uint8", "|u1", 1},
                                        {"int32", "<i4", 4},   {"int64", "<i8", 8},   {"bool", "|b1", 1}};
  return table[static_cast<int>(t)];
}
inline constexpr DType kAllDTypes[] = {DType::float32, DType::float64, DType::uint8,
                                       DType::int32,   DType::int64,   DType::boolean};

template <class>
inline constexpr bool kAlwaysFalse = false;

}  // namespace detail

inline const char* dtype_name(DType t) { return detail::dtype_info(t).name; }
inline const char* dtype_descr(DType t) { return detail::dtype_info(t).descr; }
inline std::size_t dtype_size(DType t) { return detail::dtype_info(t).size; }

inline std::optional<DType> dtype_from_name(std::string_view name) {
  for (DType t : detail::kAllDTypes)
    if (name == dtype_name(t)) return t;
  return std::nullopt;
}

// Accepts the little-endian descr of each dtype; single-byte types with any byte-order mark.
inline std::optional<DType> dtype_from_descr(std::string_view descr) {
  for (DType t : detail::kAllDTypes) {
    const std::string_view d = dtype_descr(t);
    if (descr == d) return t;
    if (dtype_size(t) == 1 && descr.size() == 3 && descr.substr(1) == d.substr(1) &&
        (descr[0] == '<' || descr[0] == '>' || descr[0] == '=' || descr[0] == '|'))
      return t;
  }
  return std::nullopt;
}

template <class T>
constexpr DType dtype_of() {
  using U = std::remove_cv_t<T>;
  if constexpr (std::is_same_v<U, float>) return DType::float32;
  else if constexpr (std::is_same_v<U, double>) return DType::float64;
  else if constexpr (std::is_same_v<U, bool>) {
    static_assert(sizeof(bool) == 1);
    return DType::boolean;
  } else if constexpr (std::is_integral_v<U> && std::is_unsigned_v<U> && sizeof(U) == 1) return DType::uint8;
  else if constexpr (std::is_integral_v<U> && std::is_signed_v<U> && sizeof(U) == 4) return DType::int32;
  else if constexpr (std::is_integral_v<U> && std::is_signed_v<U> && sizeof(U) == 8) return DType::int64;
  else static_assert(detail::kAlwaysFalse<U>, "no .npy dtype for this C++ type");
}

// Python's tuple notation, as numpy prints shapes: "()", "(5,)", "(3, 4)".
inline std::string shape_string(const Shape& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

// Number of elements, or nullopt if it overflows size_t.
inline std::optional<std::size_t> shape_count(const Shape& shape) {
  std::size_t n = 1;
  for (std::size_t d : shape) {
    if (d != 0 && n > std::numeric_limits<std::size_t>::max() / d) return std::nullopt;
    n *= d;
  }
  return n;
}

// Magic, version 1.0, header length and the header dictionary padded to a multiple of 64 bytes.
inline std::string encode_npy_header(DType dtype, const Shape& shape) {
  std::string dict = std::string("{'descr': '") + dtype_descr(dtype) + "', 'fortran_order': False, 'shape': " +
                     shape_string(shape) + ", }";
  const std::size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  if (dict.size() > 65535) throw NpyError(".npy header for shape " + shape_string(shape) + " exceeds 65535 bytes");
  std::string header = "\x93NUMPY";
  header += '\x01';
  header += '\x00';
  header += static_cast<char>(dict.size() & 0xff);
  header += static_cast<char>(dict.size() >> 8);
  return header + dict;
}

class NpyArray;
inline NpyArray parse_npy(std::vector<char> file, std::string source);

// An array read from a .npy file: dtype, shape and the data bytes (kept inside the file image).
class NpyArray {
 public:
  NpyArray() = default;
  DType dtype() const { return dtype_; }
  const Shape& shape() const { return shape_; }
  std::size_t count() const { return count_; }
  std::size_t nbytes() const { return count_ * dtype_size(dtype_); }
  const char* data() const { return file_.data() + offset_; }
  const std::string& source() const { return source_; }

  // Copies the elements into dst (count() of them); T must match the dtype exactly.
  template <class T>
  void copy_to(T* dst) const {
    require_dtype(dtype_of<T>());
    if (count_) std::memcpy(static_cast<void*>(dst), data(), nbytes());
  }
  template <class T>
  std::vector<T> to_vector() const {
    std::vector<T> v(count_);
    if constexpr (std::is_same_v<T, bool>) {  // std::vector<bool> has no data()
      require_dtype(DType::boolean);
      for (std::size_t i = 0; i < count_; ++i) v[i] = data()[i] != 0;
    } else {
      copy_to(v.data());
    }
    return v;
  }
  void require_dtype(DType expected) const {
    if (expected != dtype_)
      throw NpyError(source_ + ": dtype: expected '" + dtype_descr(expected) + "' (" + dtype_name(expected) + "), found '" +
                     dtype_descr(dtype_) + "' (" + dtype_name(dtype_) + ")");
  }
  void require_shape(const Shape& expected) const {
    if (expected != shape_)
      throw NpyError(source_ + ": shape: expected " + shape_string(expected) + ", found " + shape_string(shape_));
  }

 private:
  friend NpyArray parse_npy(std::vector<char> file, std::string source);
  std::vector<char> file_;
  std::size_t offset_ = 0;
  DType dtype_ = DType::float32;
  Shape shape_;
  std::size_t count_ = 0;
  std::string source_;
};

namespace detail {

[[noreturn]] inline void npy_fail(const std::string& source, const std::string& what) {
  throw NpyError(source + ": " + what);
}

inline std::string printable_prefix(const char* p, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(p[i]);
    if (c >= 32 && c < 127 && c != '\\') {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

// Parser for the Python-literal header dictionary, e.g. {'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }
class NpyHeaderParser {
 public:
  NpyHeaderParser(std::string_view text, const std::string& source) : s_(text), source_(source) {}

  void parse(std::string& descr, bool& fortran_order, Shape& shape) {
    bool seen[3] = {false, false, false};
    skip_space();
    expect('{');
    for (skip_space(); !accept('}'); skip_space()) {
      const std::string key = string_literal();
      skip_space();
      expect(':');
      skip_space();
      int k = -1;
      if (key == "descr") {
        k = 0;
        descr = string_literal();
      } else if (key == "fortran_order") {
        k = 1;
        fortran_order = boolean_literal();
      } else if (key == "shape") {
        k = 2;
        shape = tuple_literal();
      } else {
        fail("unexpected key '" + printable_prefix(key.data(), key.size()) + "', expected only 'descr', 'fortran_order' and 'shape'");
      }
      if (seen[k]) fail("key '" + key + "' appears twice");
      seen[k] = true;
      skip_space();
      if (!accept(',')) {
        skip_space();
        expect('}');
        break;
      }
    }
    skip_space();
    if (i_ != s_.size()) fail("unexpected text after the dictionary");
    const char* names[3] = {"descr", "fortran_order", "shape"};
    for (int k = 0; k < 3; ++k)
      if (!seen[k]) fail(std::string("missing key '") + names[k] + "'");
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw NpyError(source_ + ": header dictionary at offset " + std::to_string(i_) + ": " + what);
  }
  void skip_space() {
    while (i_ < s_.size() && (s_[i_] == ' ' || s_[i_] == '\n' || s_[i_] == '\t' || s_[i_] == '\r')) ++i_;
  }
  bool accept(char c) {
    if (i_ < s_.size() && s_[i_] == c) {
      ++i_;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!accept(c)) fail(std::string("expected '") + c + "', found " + found());
  }
  std::string found() const {
    if (i_ >= s_.size()) return "end of header";
    const unsigned char c = static_cast<unsigned char>(s_[i_]);
    if (c >= 32 && c < 127) return std::string("'") + static_cast<char>(c) + "'";
    char buf[16];
    std::snprintf(buf, sizeof buf, "byte 0x%02x", c);
    return buf;
  }
  std::string string_literal() {
    if (i_ >= s_.size() || (s_[i_] != '\'' && s_[i_] != '"')) fail("expected a quoted string, found " + found());
    const char quote = s_[i_++];
    const std::size_t start = i_;
    while (i_ < s_.size() && s_[i_] != quote) {
      if (s_[i_] == '\\' || s_[i_] == '\n') fail("unsupported character in string");
      ++i_;
    }
    if (i_ >= s_.size()) fail("unterminated string");
    return std::string(s_.substr(start, i_++ - start));
  }
  bool boolean_literal() {
    for (const bool value : {true, false}) {
      const std::string_view word = value ? "True" : "False";
      if (s_.substr(i_, word.size()) == word) {
        i_ += word.size();
        return value;
      }
    }
    fail("expected True or False, found " + found());
  }
  Shape tuple_literal() {
    Shape shape;
    expect('(');
    for (skip_space(); !accept(')'); skip_space()) {
      shape.push_back(integer_literal());
      skip_space();
      if (!accept(',')) {
        skip_space();
        expect(')');
        break;
      }
    }
    if (shape.size() > 64) fail("more than 64 dimensions");
    return shape;
  }
  std::size_t integer_literal() {
    if (i_ >= s_.size() || s_[i_] < '0' || s_[i_] > '9') fail("expected a non-negative integer, found " + found());
    std::size_t v = 0;
    for (; i_ < s_.size() && s_[i_] >= '0' && s_[i_] <= '9'; ++i_) {
      const std::size_t digit = static_cast<std::size_t>(s_[i_] - '0');
      if (v > (std::numeric_limits<std::size_t>::max() - digit) / 10) fail("dimension too large");
      v = v * 10 + digit;
    }
    accept('L');  // Python 2 long literals in old files
    return v;
  }

  std::string_view s_;
  const std::string& source_;
  std::size_t i_ = 0;
};

}  // namespace detail

namespace detail {

struct NpyLayout {
  DType dtype = DType::float32;
  Shape shape;
  std::size_t count = 0;   // elements
  std::size_t offset = 0;  // of the data
};

// Validates the header at the start of p (`available` bytes: the whole file, or its start) and
// that a file of `file_size` bytes holds exactly that header plus the data its shape needs.
// Reads nothing beyond the header.
inline NpyLayout parse_npy_layout(const char* p, std::size_t available, std::size_t file_size, const std::string& source) {
  const auto fail = [&](const std::string& what) { detail::npy_fail(source, what); };
  const std::size_t size = file_size;
  if (available < 6 || std::memcmp(p, "\x93NUMPY", 6) != 0)
    fail("not an .npy file: expected magic \\x93NUMPY, found '" + detail::printable_prefix(p, std::min<std::size_t>(available, 6)) +
         "'" + (size < 6 ? " (file has only " + std::to_string(size) + " bytes)" : ""));
  if (available < 8) fail("truncated: the file ends inside the version field (" + std::to_string(size) + " bytes)");
  const int major = static_cast<unsigned char>(p[6]), minor = static_cast<unsigned char>(p[7]);
  if ((major != 1 && major != 2 && major != 3) || minor != 0)
    fail("unsupported format version: expected 1.0, 2.0 or 3.0, found " + std::to_string(major) + "." + std::to_string(minor));
  const std::size_t len_bytes = major == 1 ? 2 : 4;
  if (available < 8 + len_bytes)
    fail("truncated: the file ends inside the header length field (" + std::to_string(size) + " bytes)");
  std::size_t header_len = 0;
  for (std::size_t i = 0; i < len_bytes; ++i) header_len |= std::size_t(static_cast<unsigned char>(p[8 + i])) << (8 * i);
  const std::size_t offset = 8 + len_bytes + header_len;
  if (offset > size)
    fail("truncated: the header length field says the data starts at byte " + std::to_string(offset) + ", but the file has " +
         std::to_string(size) + " bytes");
  if (offset > available)
    fail("header of " + std::to_string(offset) + " bytes: longer than the " + std::to_string(available) + " bytes read for it");

  std::string descr;
  bool fortran_order = false;
  NpyLayout layout;
  detail::NpyHeaderParser(std::string_view(p + 8 + len_bytes, header_len), source).parse(descr, fortran_order, layout.shape);

  const std::optional<DType> dtype = dtype_from_descr(descr);
  if (!dtype)
    fail("dtype: expected one of '<f4', '<f8', '|u1', '<i4', '<i8', '|b1' (little-endian), found '" +
         detail::printable_prefix(descr.data(), descr.size()) + "'");
  if (fortran_order) fail("fortran_order: expected False (C order), found True; save np.ascontiguousarray(a) instead");
  const std::optional<std::size_t> count = shape_count(layout.shape);
  if (!count || *count > std::numeric_limits<std::size_t>::max() / dtype_size(*dtype))
    fail("shape " + shape_string(layout.shape) + " is too large");
  const std::size_t nbytes = *count * dtype_size(*dtype);
  if (size - offset != nbytes)
    fail("file length: expected " + std::to_string(offset + nbytes) + " bytes (" + std::to_string(offset) + " header + " +
         std::to_string(nbytes) + " data for shape " + shape_string(layout.shape) + " " + dtype_name(*dtype) + "), found " +
         std::to_string(size) + (size - offset < nbytes ? " (truncated)" : " (trailing bytes)"));
  layout.dtype = *dtype;
  layout.count = *count;
  layout.offset = offset;
  return layout;
}

// Headers are read with at most this many bytes (numpy writes a few hundred).
inline constexpr std::size_t kMaxNpyHeaderBytes = std::size_t(1) << 20;

}  // namespace detail

// Parses and validates a whole .npy file image; `source` names it in error messages.
inline NpyArray parse_npy(std::vector<char> file, std::string source) {
  detail::NpyLayout layout = detail::parse_npy_layout(file.data(), file.size(), file.size(), source);
  const char* data = file.data() + layout.offset;
  if (layout.dtype == DType::boolean)
    for (std::size_t i = 0; i < layout.count; ++i)
      if (data[i] != 0 && data[i] != 1)
        detail::npy_fail(source, "bool data: element " + std::to_string(i) + " has byte value " +
                                     std::to_string(static_cast<unsigned char>(data[i])) + ", expected 0 or 1");
  NpyArray a;
  a.file_ = std::move(file);
  a.offset_ = layout.offset;
  a.dtype_ = layout.dtype;
  a.shape_ = std::move(layout.shape);
  a.count_ = layout.count;
  a.source_ = std::move(source);
  return a;
}

// Reads a regular file (see detail::RegularFileReader): its header must account for the file's
// size (from fstat) before the data is read.
inline NpyArray read_npy(const std::filesystem::path& file) {
  std::vector<char> bytes;
  try {
    const detail::RegularFileReader reader(file);
    const std::vector<char> head = reader.read(std::min(reader.size(), detail::kMaxNpyHeaderBytes));
    detail::parse_npy_layout(head.data(), head.size(), reader.size(), file.string());
    bytes = reader.read_all();
  } catch (const NpyError&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw NpyError(e.what());
  }
  return parse_npy(std::move(bytes), file.string());
}

// Reads `file` into dst, which holds shape_count(expected) elements; dtype and shape must match.
template <class T>
void read_npy_into(const std::filesystem::path& file, const Shape& expected, T* dst) {
  const NpyArray a = read_npy(file);
  a.require_dtype(dtype_of<T>());
  a.require_shape(expected);
  a.copy_to(dst);
}

template <class T>
std::vector<T> read_npy_vector(const std::filesystem::path& file, Shape* shape = nullptr) {
  const NpyArray a = read_npy(file);
  std::vector<T> v = a.to_vector<T>();
  if (shape) *shape = a.shape();
  return v;
}

// Writes nbytes of C-order data as a .npy file, atomically (a partial file is never visible).
inline void write_npy(const std::filesystem::path& file, DType dtype, const Shape& shape, const void* data, std::size_t nbytes) {
  const std::optional<std::size_t> count = shape_count(shape);
  if (!count || *count > std::numeric_limits<std::size_t>::max() / dtype_size(dtype) || *count * dtype_size(dtype) != nbytes)
    throw NpyError(file.string() + ": data size: shape " + shape_string(shape) + " " + dtype_name(dtype) + " needs " +
                   (count ? std::to_string(*count) + " elements" : std::string("too many elements")) + ", given " +
                   std::to_string(nbytes) + " bytes");
  const std::string header = encode_npy_header(dtype, shape);
  try {
    detail::write_file_atomic(file, {header, std::string_view(static_cast<const char*>(data), nbytes)});
  } catch (const std::runtime_error& e) {
    throw NpyError(e.what());
  }
}

template <class T>
void write_npy(const std::filesystem::path& file, const Shape& shape, const T* data) {
  const std::optional<std::size_t> count = shape_count(shape);
  write_npy(file, dtype_of<T>(), shape, data, count ? *count * sizeof(T) : 0);
}

// Calls f(pointer, rows, cols) on m's contiguous column-major bytes, copying only if m is not.
template <class Derived, class F>
decltype(auto) with_column_major_data(const Eigen::DenseBase<Derived>& m, F&& f) {
  using T = typename Derived::Scalar;
  using Plain = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  const Eigen::Ref<const Plain, 0, Eigen::OuterStride<>> ref(m.derived());
  if (ref.outerStride() == ref.rows() || ref.cols() <= 1) return f(ref.data(), ref.rows(), ref.cols());
  const Plain copy = ref;
  return f(copy.data(), copy.rows(), copy.cols());
}

// A rows x cols matrix (features x batch) is saved as a C-order array of shape (cols, rows).
template <class Derived>
void write_npy_matrix(const std::filesystem::path& file, const Eigen::DenseBase<Derived>& m) {
  with_column_major_data(m, [&](const auto* data, Eigen::Index rows, Eigen::Index cols) {
    write_npy(file, Shape{std::size_t(cols), std::size_t(rows)}, data);
  });
}

// Shape (B, D) becomes a D x B matrix and shape (D,) a D x 1 column.
template <class T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> to_matrix(const NpyArray& a) {
  if (a.shape().size() != 1 && a.shape().size() != 2)
    throw NpyError(a.source() + ": shape: expected (batch, features) or (features,), found " + shape_string(a.shape()));
  a.require_dtype(dtype_of<T>());
  const std::size_t rows = a.shape().back(), cols = a.shape().size() == 2 ? a.shape()[0] : 1;
  if (rows > std::size_t(std::numeric_limits<Eigen::Index>::max()) || cols > std::size_t(std::numeric_limits<Eigen::Index>::max()))
    throw NpyError(a.source() + ": shape " + shape_string(a.shape()) + " is too large for a matrix");
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  a.copy_to(m.data());
  return m;
}

template <class T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> read_npy_matrix(const std::filesystem::path& file) {
  return to_matrix<T>(read_npy(file));
}

}  // namespace cider
