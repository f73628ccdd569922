#pragma once
// Status codes returned by real-time `step` functions (DESIGN §4.5): hot paths never throw.
#include <cstdint>

namespace dapcf {

enum class Status : std::uint8_t {
  kOk = 0,
  kInvalidInput,   // non-finite or out-of-domain input rejected; output left safe
  kNotReady,       // not enough data yet (filters warming up, no reference)
  kSaturated,      // output clipped to its bounds
  kTimeout,        // solver ran out of its wall-time budget
  kSolverFailed,   // solver returned without a usable solution
  kFallback,       // output comes from a fallback path
  kInfeasible,     // problem has no solution under the constraints
};

constexpr const char* toString(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kInvalidInput: return "invalid_input";
    case Status::kNotReady: return "not_ready";
    case Status::kSaturated: return "saturated";
    case Status::kTimeout: return "timeout";
    case Status::kSolverFailed: return "solver_failed";
    case Status::kFallback: return "fallback";
    case Status::kInfeasible: return "infeasible";
  }
  return "unknown";
}

// Same as toString, with external linkage for bindings and logs.
const char* statusName(Status s);

constexpr bool isUsable(Status s) {
  return s == Status::kOk || s == Status::kSaturated || s == Status::kFallback;
}

}  // namespace dapcf
