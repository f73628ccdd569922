// dapcf._core: core layer (status codes).
#include "dapcf/core/status.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(0, core) {
  py::enum_<Status>(m, "Status")
      .value("ok", Status::kOk)
      .value("invalid_input", Status::kInvalidInput)
      .value("not_ready", Status::kNotReady)
      .value("saturated", Status::kSaturated)
      .value("timeout", Status::kTimeout)
      .value("solver_failed", Status::kSolverFailed)
      .value("fallback", Status::kFallback)
      .value("infeasible", Status::kInfeasible);
  m.def("status_usable", &isUsable, "True when an output with this status may be used");
}
