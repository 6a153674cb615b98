// Status and Result<T>: the outcome of a non-RT operation that can fail, with the reason as text.
//
//   Status            ok, or failed with a message ("DataType 0x0020 is not supported").
//   Result<T>         a T, or failed with a message: C++20 has no std::expected; this is the small
//                     part of it the project uses.
//   Failure{message}  converts to either, so that a function returns `Failure{"why"}` on its
//                     error path and its value (or Status{}) otherwise.
//
// The one error type of non-RT operations. Exceptions stay at the configuration and design boundary
// (ConfigError with FILE:LINE, DesignError, EdsError); RT code reports with plain status enums and
// never allocates, so it does not use these (the message is a std::string). Reading value() of a
// failed Result is a programming error (checked by assert).
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace hdtorque {

struct Failure {
  std::string message;
};

class [[nodiscard]] Status {
 public:
  Status() = default;  // ok
  Status(Failure f) : failed_(true), message_(std::move(f.message)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const noexcept { return !failed_; }
  explicit operator bool() const noexcept { return ok(); }
  // Why it failed; empty when ok().
  const std::string& message() const noexcept { return message_; }

 private:
  bool failed_ = false;
  std::string message_;
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(Failure f) : message_(std::move(f.message)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const noexcept { return value_.has_value(); }
  explicit operator bool() const noexcept { return ok(); }
  // Why it failed; empty when ok().
  const std::string& message() const noexcept { return message_; }
  Status status() const { return ok() ? Status{} : Status{Failure{message_}}; }

  T& value() & {
    assert(ok());
    return *value_;
  }
  const T& value() const& {
    assert(ok());
    return *value_;
  }
  T&& value() && {
    assert(ok());
    return std::move(*value_);
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  // The value, or `fallback` when it failed.
  T value_or(T fallback) const& { return ok() ? *value_ : std::move(fallback); }

 private:
  std::optional<T> value_;
  std::string message_;
};

}  // namespace hdtorque
