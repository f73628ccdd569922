// dapcf._core: estimation layer (Butterworth filters, force/torque observers, disturbance
// intensity, the dual-loop observer, the state estimator's parameters).
#include "dapcf/estimation/butterworth.hpp"
#include "dapcf/estimation/disturbance_intensity.hpp"
#include "dapcf/estimation/dual_loop_observer.hpp"
#include "dapcf/estimation/error_state_filter.hpp"
#include "dapcf/estimation/force_observer.hpp"
#include "dapcf/estimation/state_estimator.hpp"
#include "dapcf/estimation/torque_observer.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(30, estimation) {
  bindParams<ButterworthParams>(m, "ButterworthParams", "Second-order Butterworth low-pass (bilinear, pre-warped)");
  m.def("butterworth_settling_time_5pct", &butterworthSettlingTime5pct, py::arg("cutoff_hz"),
        "Time after which a step response stays within 5 %: 0.466 / cutoff_hz");

  py::class_<ButterworthLowPass<3>>(m, "ButterworthLowPass3")
      .def(py::init<const ButterworthParams&>(), py::arg("params"))
      .def("reset", &ButterworthLowPass<3>::reset, py::arg("x0"))
      .def("clear", &ButterworthLowPass<3>::clear)
      .def("step", [](ButterworthLowPass<3>& f, const Vec3& x) { return Vec3(f.step(x)); }, py::arg("x"))
      .def_property_readonly("value", [](const ButterworthLowPass<3>& f) { return Vec3(f.value()); });

  bindParams<ForceObserverParams>(m, "ForceObserverParams", "Outer INDI force observer, paper eq. (outer)");
  bindParams<TorqueObserverParams>(m, "TorqueObserverParams", "Inner INDI torque observer, paper eq. (inner)");
  bindParams<DisturbanceIntensityParams>(m, "DisturbanceIntensityParams", "d = w_f |f| + w_tau |tau| and its sliding-window peak");
  bindParams<ObserverParams>(m, "ObserverParams", "Dual-loop INDI observers, paper §III-B");

  bindParams<ErrorStateFilterParams>(m, "ErrorStateFilterParams",
                                     "Error-state Kalman filter: IMU at its rate + delayed odometry (error_state_filter.hpp)");
  py::enum_<EstimatorKind>(m, "EstimatorKind")
      .value("observer_prediction", EstimatorKind::kObserverPrediction)
      .value("eskf", EstimatorKind::kEskf);

  py::class_<ObserverOutput>(m, "ObserverOutput")
      .def(py::init<>())
      .def_readwrite("estimate", &ObserverOutput::estimate)
      .def_readwrite("filtered", &ObserverOutput::filtered);

  py::class_<DualLoopObserver>(m, "DualLoopObserver",
                               "Outer force + inner torque INDI observers and the disturbance intensity")
      .def(py::init<const VehicleParams&, const ObserverParams&>(), py::arg("vehicle"), py::arg("params"))
      .def("reset", &DualLoopObserver::reset)
      .def("add_imu", &DualLoopObserver::addImu, py::arg("sample"))
      .def("add_rotor_speed", &DualLoopObserver::addRotorSpeed, py::arg("sample"))
      .def("add_odometry", &DualLoopObserver::addOdometry, py::arg("sample"))
      .def(
          "step",
          [](DualLoopObserver& o, double t_s) {
            ObserverOutput out;
            const Status s = o.step(t_s, &out);
            return py::make_tuple(s, out);
          },
          py::arg("t_s"), "Returns (Status, ObserverOutput)")
      .def("start_calibration", &DualLoopObserver::startCalibration)
      .def("clear_calibration", &DualLoopObserver::clearCalibration)
      .def("set_calibration", &DualLoopObserver::setCalibration, py::arg("force_offset_B"), py::arg("torque_offset_B"))
      .def_property_readonly("calibrating", &DualLoopObserver::calibrating)
      .def_property_readonly("calibrated", &DualLoopObserver::calibrated)
      .def_property_readonly("force_offset_B", [](const DualLoopObserver& o) { return Vec3(o.forceOffsetB()); })
      .def_property_readonly("torque_offset_B", [](const DualLoopObserver& o) { return Vec3(o.torqueOffsetB()); })
      .def_property_readonly("params", &DualLoopObserver::params);

  py::class_<SlidingWindowMax>(m, "SlidingWindowMax", "Peak over [t - window, t], O(1) amortised per push")
      .def(py::init<double, std::size_t>(), py::arg("window_s"), py::arg("capacity"))
      .def("reset", &SlidingWindowMax::reset)
      .def(
          "push",
          [](SlidingWindowMax& w, double t_s, double v) {
            double peak = kNaN;
            const Status s = w.push(t_s, v, &peak);
            return py::make_tuple(s, peak);
          },
          py::arg("t_s"), py::arg("value"), "Returns (Status, peak)")
      .def_property_readonly("peak", &SlidingWindowMax::peak);

  py::class_<DisturbanceIntensity>(m, "DisturbanceIntensity")
      .def(py::init<const DisturbanceIntensityParams&>(), py::arg("params"))
      .def("intensity", &DisturbanceIntensity::intensity, py::arg("f_ext_W"), py::arg("tau_ext_B"));
}
