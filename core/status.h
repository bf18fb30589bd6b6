// Status and StatusOr: how errors cross node, plugin and tool boundaries.
//
// A ~100-line type of absl::Status's shape (code + message), kept in-tree so that the
// plugin ABI is ours and no extra dependency has to match between host and plugins
// (docs/engine.md). Node APIs return Status; exceptions from
// LibTorch, OpenCV or protobuf are converted at the node boundary (core/torch_guard.h).
#pragma once

#include <optional>
#include <ostream>
#include <sstream>
#include <string>
#include <utility>

namespace tbp {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,     // bad config, bad option value, malformed input file
  kNotFound,            // missing file, unknown node type, unknown stream
  kAlreadyExists,       // duplicate registry name, duplicate node name
  kFailedPrecondition,  // e.g. plugin ABI mismatch, Process before Open
  kOutOfRange,          // a source has no more packets (normal end of stream)
  kDataLoss,            // truncated or corrupt data
  kCancelled,           // the graph was cancelled after another node's error
  kUnimplemented,
  kInternal,  // a library threw, or an invariant broke
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // "INVALID_ARGUMENT: message", or "OK".
  std::string ToString() const;

  // Returns a copy whose message is "<prefix>: <message>"; used to add context such as
  // "node 'bev' sample 3f2a..." as an error travels outwards.
  Status WithPrefix(const std::string& prefix) const;

  void IgnoreError() const {}

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status OkStatus() { return Status(); }
inline Status InvalidArgumentError(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
inline Status NotFoundError(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
inline Status AlreadyExistsError(std::string m) { return {StatusCode::kAlreadyExists, std::move(m)}; }
inline Status FailedPreconditionError(std::string m) { return {StatusCode::kFailedPrecondition, std::move(m)}; }
inline Status OutOfRangeError(std::string m) { return {StatusCode::kOutOfRange, std::move(m)}; }
inline Status DataLossError(std::string m) { return {StatusCode::kDataLoss, std::move(m)}; }
inline Status UnimplementedError(std::string m) { return {StatusCode::kUnimplemented, std::move(m)}; }
inline Status InternalError(std::string m) { return {StatusCode::kInternal, std::move(m)}; }

// What a source returns when it has emitted its last packet (MediaPipe's StatusStop).
inline Status StopStatus() { return OutOfRangeError("end of stream"); }
inline bool IsStop(const Status& s) { return s.code() == StatusCode::kOutOfRange; }

std::ostream& operator<<(std::ostream& os, const Status& s);

// A value or the error that prevented it.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}         // NOLINT: implicit like absl
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT
    if (status_.ok()) status_ = InternalError("StatusOr constructed from an OK Status");
  }

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  const T& value() const& { return *value_; }
  T& value() & { return *value_; }
  T&& value() && { return std::move(*value_); }
  const T& operator*() const& { return *value_; }
  T& operator*() & { return *value_; }
  const T* operator->() const { return &*value_; }
  T* operator->() { return &*value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

// Builds an error message with stream syntax: return InvalidArgumentError(StrCat() << ...).
class StrCat {
 public:
  template <typename V>
  StrCat& operator<<(const V& v) {
    os_ << v;
    return *this;
  }
  operator std::string() const { return os_.str(); }  // NOLINT
  std::string str() const { return os_.str(); }

 private:
  std::ostringstream os_;
};

}  // namespace tbp

#define TBP_STATUS_CONCAT_INNER(a, b) a##b
#define TBP_STATUS_CONCAT(a, b) TBP_STATUS_CONCAT_INNER(a, b)

// Returns from the enclosing function if `expr` (a Status) is not OK.
#define TBP_RETURN_IF_ERROR(expr)              \
  do {                                         \
    ::tbp::Status tbp_status_ = (expr);        \
    if (!tbp_status_.ok()) return tbp_status_; \
  } while (0)

// `lhs = value of expr` (a StatusOr), or returns its error.
#define TBP_ASSIGN_OR_RETURN(lhs, expr) TBP_ASSIGN_OR_RETURN_IMPL(TBP_STATUS_CONCAT(tbp_statusor_, __LINE__), lhs, expr)
#define TBP_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                              \
  if (!tmp.ok()) return tmp.status();             \
  lhs = std::move(tmp).value()

// Returns InvalidArgument with a message if `cond` is false:
//   TBP_RET_CHECK(x > 0, "x must be positive, got " << x);
#define TBP_RET_CHECK(cond, msg)                                             \
  do {                                                                       \
    if (!(cond)) return ::tbp::InvalidArgumentError(::tbp::StrCat() << msg); \
  } while (0)
