// dapcf._core: the inner INDI rate loop (control layer).
#include "dapcf/control/indi_rate_loop.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(40, control_indi) {
  py::enum_<RateLoopMode>(m, "RateLoopMode")
      .value("indi", RateLoopMode::kIndi)
      .value("pass_through", RateLoopMode::kPassThrough);
  py::class_<IndiParams>(m, "IndiParams", "Inner INDI rate loop (paper §III-B)")
      .def(py::init<>())
      .def_readwrite("mode", &IndiParams::mode)
      .def_readwrite("rate_gain_1_s", &IndiParams::rate_gain_1_s)
      .def_readwrite("use_acceleration_feedforward", &IndiParams::use_acceleration_feedforward)
      .def_readwrite("yaw_rate_max_rad_s", &IndiParams::yaw_rate_max_rad_s)
      .def_readwrite("angular_accel_max_rad_s2", &IndiParams::angular_accel_max_rad_s2)
      .def("validate", &IndiParams::validate);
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
