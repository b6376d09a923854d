#pragma once
// Fast text output for large files (OBJ meshes of hundreds of thousands of vertices).
//
// Numbers are formatted with std::to_chars: a double as the shortest decimal form that reads back to the very
// same double (as exact as "%.17g", often shorter), several times faster than snprintf. The text collects in a
// buffer that goes to the stream in large writes. The stream's state is the caller's to check after flush().
#include <charconv>
#include <ostream>
#include <string>
#include <string_view>
#include <type_traits>

namespace inflatable {

// Appends x to s: a double in its shortest exact decimal form, an integer in full (std::to_chars).
template <class T>
void append_number(std::string& s, T x) {
  char b[40];
  s.append(b, std::to_chars(b, b + sizeof b, x).ptr);
}

class TextWriter {
 public:
  explicit TextWriter(std::ostream& out) : out_(out) { buf_.reserve(kChunk + 512); }
  TextWriter(const TextWriter&) = delete;
  TextWriter& operator=(const TextWriter&) = delete;
  ~TextWriter() { flush(); }

  TextWriter& operator<<(std::string_view s) {
    buf_.append(s);
    return spill();
  }
  TextWriter& operator<<(char c) {
    buf_.push_back(c);
    return spill();
  }
  // Integers and floating-point numbers (as above); no other types, so that a char or a bool is never
  // taken for a number by accident.
  template <class T, std::enable_if_t<std::is_arithmetic_v<T> && !std::is_same_v<T, char> &&
                                          !std::is_same_v<T, bool>, int> = 0>
  TextWriter& operator<<(T x) {
    append_number(buf_, x);
    return spill();
  }
  void flush() {
    if (!buf_.empty()) out_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    buf_.clear();
  }

 private:
  static constexpr std::size_t kChunk = std::size_t{1} << 20;
  TextWriter& spill() {
    if (buf_.size() >= kChunk) flush();
    return *this;
  }
  std::ostream& out_;
  std::string buf_;
};

}  // namespace inflatable
