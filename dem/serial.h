// Little binary writer/reader for checkpoints: fixed-width little-endian
// values (this project targets x86-64/aarch64 Linux, both little-endian) and
// length-prefixed vectors. The reader never reads past the end and reports
// truncation as an error instead of producing a half-restored state.
#pragma once

#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "common/status.h"

namespace granlab {

class Writer {
 public:
  // A checkpoint opens with what it is and its format's version.
  Writer(std::uint32_t magic, std::uint32_t version) {
    put(magic);
    put(version);
  }
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* c = reinterpret_cast<const char*>(&v);
    out_.append(c, sizeof(T));
  }
  // A vector as its length and elements, so one visitor writes any field.
  template <class T>
  void put(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    if (!v.empty()) out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  // An optional as a presence byte and its value (T{} when absent).
  template <class T>
  void put(const std::optional<T>& v) {
    put<std::uint8_t>(v.has_value());
    put<T>(v.value_or(T{}));
  }
  void put_str(std::string_view s) {
    put<std::uint64_t>(s.size());
    out_.append(s.data(), s.size());
  }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  template <class T>
  bool get(T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (in_.size() - pos_ < sizeof(T)) return fail();
    std::memcpy(&v, in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  template <class T>
  bool get(std::vector<T>& v) {
    constexpr std::uint64_t kMaxLen = 1ull << 32;
    std::uint64_t n = 0;
    if (!get(n) || n > kMaxLen || n > (in_.size() - pos_) / sizeof(T)) return fail();
    v.resize(n);
    if (n) std::memcpy(v.data(), in_.data() + pos_, n * sizeof(T));
    pos_ += n * sizeof(T);
    return true;
  }
  template <class T>
  bool get(std::optional<T>& v) {
    std::uint8_t has = 0;
    T x{};
    if (!get(has) || !get(x)) return false;
    v = has ? std::optional<T>(x) : std::nullopt;
    return true;
  }
  // A bool as the byte put<bool> wrote; any byte but 0 reads as true.
  bool get(bool& b) {
    std::uint8_t v = 0;
    if (!get(v)) return false;
    b = v != 0;
    return true;
  }
  bool get_str(std::string& s) {
    std::uint64_t n = 0;
    if (!get(n) || n > in_.size() - pos_) return fail();
    s.assign(in_.data() + pos_, n);
    pos_ += n;
    return true;
  }
  bool ok() const { return ok_; }
  bool at_end() const { return pos_ == in_.size(); }

 private:
  bool fail() {
    ok_ = false;
    return false;
  }
  std::string_view in_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

}  // namespace granlab
