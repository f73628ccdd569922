// dapcf._core: the inner INDI rate loop (control layer).
#include "dapcf/control/indi_rate_loop.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(40, control_indi) {
  py::enum_<RateLoopMode>(m, "RateLoopMode")
      .value("indi", RateLoopMode::kIndi)
      .value("pass_through", RateLoopMode::kPassThrough);
  bindParams<IndiParams>(m, "IndiParams", "Inner INDI rate loop (paper §III-B)");
  py::class_<IndiRateLoop>(m, "IndiRateLoop")
      .def(py::init<const VehicleParams&, const IndiParams&>(), py::arg("vehicle"), py::arg("params"))
      .def("reset", &IndiRateLoop::reset)
      .def(
          "step",
          [](IndiRateLoop& l, double t_s, const RateCommand& cmd, const FilteredSignals& f) {
            RotorCommand out;
            const Status s = l.step(t_s, cmd, f, &out);
            return py::make_tuple(s, out);
          },
          py::arg("t_s"), py::arg("command"), py::arg("filtered"), "Returns (Status, RotorCommand)")
      .def(
          "allocate",
          [](const IndiRateLoop& l, const Vec4& wrench) {
            Vec4 u;
            const bool clipped = l.allocate(wrench, &u);
            return py::make_tuple(u, clipped);
          },
          py::arg("wrench"), "Prioritised saturation of [T; tau]: returns (rotor thrusts, clipped)")
      .def_property_readonly("desired_torque", [](const IndiRateLoop& l) { return Vec3(l.desiredTorque()); })
      .def_property_readonly("params", &IndiRateLoop::params);
}
