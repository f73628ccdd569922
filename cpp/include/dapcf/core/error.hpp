#pragma once
// Set-up errors (DESIGN §4.5): bad user input throws ConfigError naming the field and the
// bound; Python sees dapcf.ConfigError. Broken invariants abort through DAPCF_CHECK, which
// stays active in release builds.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

namespace dapcf {

class ConfigError : public std::invalid_argument {
 public:
  ConfigError(std::string field, const std::string& message)
      : std::invalid_argument(field + ": " + message), field_(std::move(field)), message_(message) {}
  const std::string& field() const noexcept { return field_; }
  const std::string& message() const noexcept { return message_; }

 private:
  std::string field_;
  std::string message_;
};

// Runs a nested struct's validate() and prefixes the field path: "sensors" + "imu.rate_hz".
template <typename F>
void validateNested(const std::string& prefix, F&& validate) {
  try {
    validate();
  } catch (const ConfigError& e) {
    throw ConfigError(prefix + "." + e.field(), e.message());
  }
}

namespace detail {
template <typename T>
std::string str(const T& v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace detail

inline void requireFinite(const std::string& field, double v) {
  if (!std::isfinite(v)) throw ConfigError(field, "must be finite, got " + detail::str(v));
}

template <typename Derived>
inline void requireFinite(const std::string& field, const Eigen::MatrixBase<Derived>& v) {
  if (!v.allFinite()) throw ConfigError(field, "must be finite");
}

inline void requirePositive(const std::string& field, double v) {
  requireFinite(field, v);
  if (!(v > 0.0)) throw ConfigError(field, "must be > 0, got " + detail::str(v));
}

inline void requireNonNegative(const std::string& field, double v) {
  requireFinite(field, v);
  if (!(v >= 0.0)) throw ConfigError(field, "must be >= 0, got " + detail::str(v));
}

inline void requireInRange(const std::string& field, double v, double lo, double hi) {
  requireFinite(field, v);
  if (!(v >= lo && v <= hi))
    throw ConfigError(field, "must be in [" + detail::str(lo) + ", " + detail::str(hi) + "], got " +
                                 detail::str(v));
}

template <typename Derived>
inline void requireAllPositive(const std::string& field, const Eigen::MatrixBase<Derived>& v) {
  requireFinite(field, v);
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!(v(i) > 0.0))
      throw ConfigError(field, "every entry must be > 0, entry " + detail::str(i) + " is " +
                                   detail::str(v(i)));
}

template <typename Derived>
inline void requireAllNonNegative(const std::string& field, const Eigen::MatrixBase<Derived>& v) {
  requireFinite(field, v);
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!(v(i) >= 0.0))
      throw ConfigError(field, "every entry must be >= 0, entry " + detail::str(i) + " is " +
                                   detail::str(v(i)));
}

[[noreturn]] inline void checkFailed(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "dapcf: invariant violated: %s at %s:%d\n", expr, file, line);
  std::abort();
}

}  // namespace dapcf

#define DAPCF_CHECK(expr) \
  ((expr) ? static_cast<void>(0) : ::dapcf::checkFailed(#expr, __FILE__, __LINE__))
