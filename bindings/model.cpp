// dapcf._core: model layer (vehicle parameters, allocation, dynamics, flatness, trajectories,
// messages). Arrays cross as numpy; quaternions are [w, x, y, z].
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/dynamics.hpp"
#include "dapcf/model/flatness.hpp"
#include "dapcf/model/trajectory.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

DAPCF_BINDING(10, model) {
  py::enum_<MotorModel>(m, "MotorModel")
      .value("thrust_lag", MotorModel::kThrustLag)
      .value("speed_lag", MotorModel::kSpeedLag);

  bindParams<VehicleParams>(m, "VehicleParams", "Vehicle of paper Table I plus DESIGN §2 defaults")
      .def("hover_thrust_per_rotor_N", &VehicleParams::hoverThrustPerRotorN);

  py::class_<Allocation>(m, "Allocation", "Paper M_t: [T; tau] = M_t t, rotors FR, RL, FL, RR")
      .def(py::init<const VehicleParams&>())
      .def_property_readonly("matrix", &Allocation::matrix)
      .def_property_readonly("inverse", &Allocation::inverse)
      .def("wrench", &Allocation::wrench)
      .def("thrusts", &Allocation::thrusts)
      .def("rotor_position_B", &Allocation::rotorPositionB)
      .def("yaw_sign", &Allocation::yawSign)
      .def("thrust_from_rpm", py::overload_cast<const Vec4&>(&Allocation::thrustFromRpm, py::const_))
      .def("rpm_from_thrust", py::overload_cast<const Vec4&>(&Allocation::rpmFromThrust, py::const_));

  py::class_<VehicleState>(m, "VehicleState")
      .def(py::init<>())
      .def_readwrite("p_W", &VehicleState::p_W)
      .def_readwrite("q_WB", &VehicleState::q_WB)
      .def_readwrite("v_W", &VehicleState::v_W)
      .def_readwrite("w_B", &VehicleState::w_B)
      .def_readwrite("thrust_N", &VehicleState::thrust_N)
      .def("to_vector", &VehicleState::toVector)
      .def_static("from_vector", &VehicleState::fromVector)
      .def_static("hover", &VehicleState::hover, py::arg("p_W"), py::arg("thrust_per_rotor_N"));

  py::class_<ExternalWrench>(m, "ExternalWrench")
      .def(py::init<>())
      .def(py::init([](const Vec3& f, const Vec3& tau) { return ExternalWrench{f, tau}; }), py::arg("f_ext_W"),
           py::arg("tau_ext_B") = Vec3::Zero())
      .def_readwrite("f_ext_W", &ExternalWrench::f_ext_W)
      .def_readwrite("tau_ext_B", &ExternalWrench::tau_ext_B);

  py::class_<QuadrotorModel>(m, "QuadrotorModel", "Paper eqs. (1)-(3) with motor dynamics")
      .def(py::init<const VehicleParams&>())
      .def("derivative", &QuadrotorModel::derivative, py::arg("x"), py::arg("u"), py::arg("wrench") = ExternalWrench{})
      .def(
          "jacobians",
          [](const QuadrotorModel& self, const StateVector& x, const InputVector& u, const ExternalWrench& w) {
            StateMatrix A;
            InputMatrix B;
            self.jacobians(x, u, w, &A, &B);
            return py::make_tuple(A, B);
          },
          py::arg("x"), py::arg("u"), py::arg("wrench") = ExternalWrench{})
      .def("rk4_step", &QuadrotorModel::rk4Step, py::arg("x"), py::arg("u"), py::arg("wrench"), py::arg("dt"))
      .def(
          "rk4_step_with_jacobians",
          [](const QuadrotorModel& self, const StateVector& x, const InputVector& u, const ExternalWrench& w, double dt) {
            StateVector xn;
            StateMatrix A;
            InputMatrix B;
            self.rk4StepWithJacobians(x, u, w, dt, &xn, &A, &B);
            return py::make_tuple(xn, A, B);
          },
          py::arg("x"), py::arg("u"), py::arg("wrench"), py::arg("dt"));

  py::class_<FlatOutput>(m, "FlatOutput")
      .def(py::init<>())
      .def_readwrite("t_s", &FlatOutput::t_s)
      .def_readwrite("p", &FlatOutput::p)
      .def_readwrite("v", &FlatOutput::v)
      .def_readwrite("a", &FlatOutput::a)
      .def_readwrite("j", &FlatOutput::j)
      .def_readwrite("s", &FlatOutput::s)
      .def_readwrite("yaw", &FlatOutput::yaw)
      .def_readwrite("yaw_rate", &FlatOutput::yaw_rate)
      .def_readwrite("yaw_acc", &FlatOutput::yaw_acc);

  py::class_<ReferenceState>(m, "ReferenceState")
      .def(py::init<>())
      .def_readwrite("t_s", &ReferenceState::t_s)
      .def_readwrite("p_W", &ReferenceState::p_W)
      .def_readwrite("q_WB", &ReferenceState::q_WB)
      .def_readwrite("v_W", &ReferenceState::v_W)
      .def_readwrite("w_B", &ReferenceState::w_B)
      .def_readwrite("w_dot_B", &ReferenceState::w_dot_B)
      .def_readwrite("collective_thrust_N", &ReferenceState::collective_thrust_N)
      .def_readwrite("thrust_N", &ReferenceState::thrust_N)
      .def_readwrite("cross_track_W", &ReferenceState::cross_track_W)
      .def("to_state_vector", &ReferenceState::toStateVector);

  py::class_<DifferentialFlatness>(m, "DifferentialFlatness")
      .def(py::init<const VehicleParams&>())
      .def(
          "compute",
          [](const DifferentialFlatness& self, const FlatOutput& f, const Vec3& f_ext) -> py::object {
            ReferenceState r;
            if (!self.compute(f, &r, f_ext)) return py::none();
            return py::cast(r);
          },
          py::arg("flat"), py::arg("f_ext_W") = Vec3::Zero(),
          "Reference state, or None when the flat output is non-finite or degenerate");

  py::class_<TrajectoryPiece>(m, "TrajectoryPiece")
      .def(py::init<>())
      .def(py::init([](double d, const Eigen::Matrix<double, 3, kTrajectoryDegree + 1>& c) {
             TrajectoryPiece p;
             p.duration_s = d;
             p.coeffs = c;
             return p;
           }),
           py::arg("duration_s"), py::arg("coeffs"))
      .def_readwrite("duration_s", &TrajectoryPiece::duration_s)
      .def_readwrite("coeffs", &TrajectoryPiece::coeffs);

  py::class_<PolynomialTrajectory>(m, "PolynomialTrajectory")
      .def(py::init<>())
      .def(py::init<std::vector<TrajectoryPiece>, double, double>(), py::arg("pieces"), py::arg("start_time_s"),
           py::arg("yaw_rad") = 0.0)
      .def_property_readonly("pieces", &PolynomialTrajectory::pieces)
      .def_property_readonly("start_time", &PolynomialTrajectory::startTime)
      .def_property_readonly("duration", &PolynomialTrajectory::duration)
      .def_property_readonly("end_time", &PolynomialTrajectory::endTime)
      .def_property_readonly("yaw", &PolynomialTrajectory::yaw)
      .def("sample", &PolynomialTrajectory::sample);
  m.def("quintic_piece", &quinticPiece, py::arg("p0"), py::arg("v0"), py::arg("a0"), py::arg("p1"), py::arg("v1"),
        py::arg("a1"), py::arg("duration_s"),
        "The quintic Hermite piece matching position, velocity and acceleration at both ends");
  m.def("rest_to_rest", &restToRest, py::arg("a"), py::arg("b"), py::arg("duration_s"), py::arg("t0_s") = 0.0,
        py::arg("yaw_rad") = 0.0, "Rest-to-rest quintic from a to b");
  m.def("hold_at", &holdAt, py::arg("p"), py::arg("t0_s"), py::arg("duration_s"), py::arg("yaw_rad") = 0.0);

  py::class_<ImuSample>(m, "ImuSample")
      .def(py::init<>())
      .def_readwrite("t_s", &ImuSample::t_s)
      .def_readwrite("specific_force_B", &ImuSample::specific_force_B)
      .def_readwrite("gyro_B", &ImuSample::gyro_B);
  py::class_<RotorSpeedSample>(m, "RotorSpeedSample")
      .def(py::init<>())
      .def_readwrite("t_s", &RotorSpeedSample::t_s)
      .def_readwrite("rpm", &RotorSpeedSample::rpm);
  py::class_<OdometrySample>(m, "OdometrySample")
      .def(py::init<>())
      .def_readwrite("t_s", &OdometrySample::t_s)
      .def_readwrite("p_W", &OdometrySample::p_W)
      .def_readwrite("q_WB", &OdometrySample::q_WB)
      .def_readwrite("v_W", &OdometrySample::v_W)
      .def_readwrite("w_B", &OdometrySample::w_B)
      .def_readwrite("position_information_W", &OdometrySample::position_information_W)
      .def_readwrite("attitude_std_rad", &OdometrySample::attitude_std_rad)
      .def_readwrite("degenerate_directions", &OdometrySample::degenerate_directions);
  py::class_<DisturbanceEstimate>(m, "DisturbanceEstimate")
      .def(py::init<>())
      .def_readwrite("t_s", &DisturbanceEstimate::t_s)
      .def_readwrite("f_ext_W", &DisturbanceEstimate::f_ext_W)
      .def_readwrite("tau_ext_B", &DisturbanceEstimate::tau_ext_B)
      .def_readwrite("intensity", &DisturbanceEstimate::intensity)
      .def_readwrite("peak_intensity", &DisturbanceEstimate::peak_intensity);
  py::class_<FilteredSignals>(m, "FilteredSignals")
      .def(py::init<>())
      .def_readwrite("t_s", &FilteredSignals::t_s)
      .def_readwrite("w_f_B", &FilteredSignals::w_f_B)
      .def_readwrite("w_dot_f_B", &FilteredSignals::w_dot_f_B)
      .def_readwrite("thrust_f_N", &FilteredSignals::thrust_f_N)
      .def_readwrite("tau_f_B", &FilteredSignals::tau_f_B);
  py::class_<RateCommand>(m, "RateCommand")
      .def(py::init<>())
      .def_readwrite("t_s", &RateCommand::t_s)
      .def_readwrite("collective_thrust_N", &RateCommand::collective_thrust_N)
      .def_readwrite("w_des_B", &RateCommand::w_des_B)
      .def_readwrite("w_dot_des_B", &RateCommand::w_dot_des_B)
      .def_readwrite("thrust_ff_N", &RateCommand::thrust_ff_N);
  py::class_<RotorCommand>(m, "RotorCommand")
      .def(py::init<>())
      .def_readwrite("t_s", &RotorCommand::t_s)
      .def_readwrite("thrust_N", &RotorCommand::thrust_N)
      .def_readwrite("rpm", &RotorCommand::rpm);
}
