// spatia/core/error.hpp — errors returned (never thrown across the API, never exit()) by
// every library entry point that can be handed bad input.
#pragma once

#include <string>
#include <utility>
#include <variant>

namespace spatia {

/// What kind of failure an Error is. `invalid_input` covers bad files, arguments and API
/// values (the CLI maps it to exit code 2); `resource` covers memory or device limits.
enum class ErrorCode { invalid_input, resource, io, unsupported, internal };

/// A failure with a message that names what was wrong and where (file:line where known).
struct Error {
  ErrorCode code = ErrorCode::invalid_input;
  std::string message;
};

/// Either a value or an Error. A minimal stand-in for C++23 std::expected.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}  // NOLINT(google-explicit-constructor)
  Result(Error error) : v_(std::move(error)) {}  // NOLINT(google-explicit-constructor)

  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

/// Success or an Error, for operations that return nothing.
class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT
  bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  const Error& error() const { return error_; }

 private:
  Error error_{};
  bool ok_ = true;
};

inline Error invalid_input(std::string message) {
  return Error{ErrorCode::invalid_input, std::move(message)};
}
inline Error resource_error(std::string message) {
  return Error{ErrorCode::resource, std::move(message)};
}

}  // namespace spatia
