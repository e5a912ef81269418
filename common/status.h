// Errors as values (LevelDB style): the core never throws across its API;
// every failure carries a code and a message that names the field or cause.
// The service maps codes to gRPC status at its edge only.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace granlab {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument = 1,  // bad input: names the field and its value
  kFailedPrecondition = 2,
  kNumericalFailure = 3,  // a guard fired and could not be recovered
  kInternal = 4,
  kIoError = 5,
  kUnavailable = 6,        // passing: e.g. the store locked beyond its busy timeout; retry later
  kResourceExhausted = 7,  // passing: e.g. the store's disk full; retry after space is freed
  kDataLoss = 8,           // stored data is damaged (a corrupt file): retrying cannot help
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  static Status Ok() { return {}; }
  static Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
  static Status FailedPrecondition(std::string m) { return {StatusCode::kFailedPrecondition, std::move(m)}; }
  static Status Numerical(std::string m) { return {StatusCode::kNumericalFailure, std::move(m)}; }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
  static Status Io(std::string m) { return {StatusCode::kIoError, std::move(m)}; }
  static Status Unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }
  static Status ResourceExhausted(std::string m) { return {StatusCode::kResourceExhausted, std::move(m)}; }
  static Status DataLoss(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
  static Status WithCode(StatusCode c, std::string m) { return {c, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  std::string ToString() const;

 private:
  Status(StatusCode c, std::string m) : code_(c), message_(std::move(m)) {}
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// A value or the Status explaining why there is none.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T v) : v_(std::move(v)) {}            // NOLINT: implicit on purpose
  Result(Status s) : v_(std::move(s)) {}       // NOLINT
  bool ok() const { return std::holds_alternative<T>(v_); }
  const Status& status() const {
    static const Status kOk;
    return ok() ? kOk : std::get<Status>(v_);
  }
  T& value() & { return std::get<T>(v_); }
  const T& value() const& { return std::get<T>(v_); }
  T&& value() && { return std::get<T>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  std::variant<T, Status> v_;
};

}  // namespace granlab

// Early return for Status / Result plumbing: GL_TRY(expr) returns expr's
// Status unless it is OK; GL_ASSIGN(lhs, expr) returns expr's Status unless
// the Result holds a value, which it moves into lhs (a declaration or an
// lvalue).
#define GL_TRY(expr)                         \
  do {                                       \
    ::granlab::Status gl_try_st_ = (expr);   \
    if (!gl_try_st_.ok()) return gl_try_st_; \
  } while (0)
#define GL_CONCAT_INNER(a, b) a##b
#define GL_CONCAT(a, b) GL_CONCAT_INNER(a, b)
#define GL_ASSIGN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                   \
  if (!tmp.ok()) return tmp.status();  \
  lhs = std::move(tmp).value()
#define GL_ASSIGN(lhs, expr) GL_ASSIGN_IMPL(GL_CONCAT(gl_res_, __LINE__), lhs, expr)
