// dapcf._core: the standard observer profile of `python -m dapcf.bench observer` (runtime).
#include "observer_profile_rig.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(70, observer_profile) {
  bindParams<ObserverProfileParams>(m, "ObserverProfileParams");
  py::class_<ObserverProfileResult>(m, "ObserverProfileResult")
      .def(py::init<>())
      .def_readonly("step_ns", &ObserverProfileResult::step_ns)
      .def_readonly("observer_step_ns", &ObserverProfileResult::observer_step_ns)
      .def_readonly("indi_step_ns", &ObserverProfileResult::indi_step_ns)
      .def_readonly("force_rms_error_N", &ObserverProfileResult::force_rms_error_N)
      .def_readonly("torque_rms_error_Nm", &ObserverProfileResult::torque_rms_error_Nm)
      .def_readonly("force_delay_s", &ObserverProfileResult::force_delay_s)
      .def_readonly("torque_delay_s", &ObserverProfileResult::torque_delay_s)
      .def_readonly("force_rms_error_delay_comp_N", &ObserverProfileResult::force_rms_error_delay_comp_N)
      .def_readonly("tunnel_force_rms_error_N", &ObserverProfileResult::tunnel_force_rms_error_N)
      .def_readonly("tunnel_mean_intensity", &ObserverProfileResult::tunnel_mean_intensity)
      .def_readonly("steps", &ObserverProfileResult::steps)
      .def_readonly("duration_s", &ObserverProfileResult::duration_s);
  m.def("run_observer_profile", &runObserverProfile, py::arg("vehicle"), py::arg("params"),
        py::call_guard<py::gil_scoped_release>(),
        "Standard observer profile (steps, ramps, tunnel turbulence) on the simulator: error statistics and per-step cost");
}
