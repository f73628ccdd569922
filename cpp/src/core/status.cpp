// The core layer is mostly header-only; this unit gives the library a symbol of its own and
// checks at compile time that the status helpers stay constexpr.
#include "dapcf/core/status.hpp"

namespace dapcf {
static_assert(isUsable(Status::kOk) && !isUsable(Status::kInvalidInput), "status helpers");
const char* statusName(Status s) { return toString(s); }
}  // namespace dapcf
