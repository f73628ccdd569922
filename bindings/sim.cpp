// dapcf._core: simulator core (params, sensors, effects, simulator, open-loop runs).
#include <pybind11/numpy.h>

#include "dapcf/sim/simulator.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {

// Runs a rotor-command sequence open loop (each row held for steps_per_command physics steps)
// and returns numpy arrays: time, state (17) and true external wrench, at every step or only at
// the command boundaries. The loop runs without the GIL.
py::dict runOpenLoop(Simulator& sim, const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>>& commands,
                     int steps_per_command, bool every_step) {
  if (steps_per_command < 1) throw ConfigError("steps_per_command", "must be >= 1");
  if (!commands.allFinite()) throw ConfigError("commands", "must be finite");
  const Eigen::Index n_cmd = commands.rows();
  const Eigen::Index n_rec = every_step ? n_cmd * steps_per_command + 1 : n_cmd + 1;
  py::array_t<double> t({n_rec});
  py::array_t<double> x({n_rec, static_cast<Eigen::Index>(kNx)});
  py::array_t<double> f({n_rec, Eigen::Index(3)});
  py::array_t<double> tau({n_rec, Eigen::Index(3)});
  auto tv = t.mutable_unchecked<1>();
  auto xv = x.mutable_unchecked<2>();
  auto fv = f.mutable_unchecked<2>();
  auto tauv = tau.mutable_unchecked<2>();
  Status worst = Status::kOk;
  {
    py::gil_scoped_release release;
    Eigen::Index r = 0;
    auto record = [&]() {
      tv(r) = sim.time();
      const StateVector s = sim.state().toVector();
      for (int i = 0; i < kNx; ++i) xv(r, i) = s(i);
      for (int i = 0; i < 3; ++i) {
        fv(r, i) = std::isfinite(sim.trueDisturbance().force_W(i)) ? sim.trueDisturbance().force_W(i) : 0.0;
        tauv(r, i) = std::isfinite(sim.trueDisturbance().torque_B(i)) ? sim.trueDisturbance().torque_B(i) : 0.0;
      }
      ++r;
    };
    record();
    for (Eigen::Index c = 0; c < n_cmd; ++c) {
      sim.setRotorCommand(commands.row(c).transpose());
      for (int k = 0; k < steps_per_command; ++k) {
        const Status s = sim.step();
        if (s != Status::kOk) worst = s;
        if (every_step) record();
      }
      if (!every_step) record();
    }
  }
  py::dict out;
  out["t"] = t;
  out["x"] = x;
  out["force_W"] = f;
  out["torque_B"] = tau;
  out["status"] = worst;
  return out;
}

py::list matrixRows(const Eigen::MatrixXd& m) {
  py::list rows;
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    py::list row;
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.append(m(r, c));
    rows.append(row);
  }
  return rows;
}

py::list vectorList(const Eigen::VectorXd& v) {
  py::list out;
  for (Eigen::Index i = 0; i < v.size(); ++i) out.append(v(i));
  return out;
}

// A drawn plant as plain values (the --json summary's realisation.drawn, the flight log).
py::dict realisationDict(const VehicleRealisation& r) {
  py::dict d;
  d["mass_kg"] = r.body.mass_kg;
  d["inertia_kg_m2"] = vectorList(r.body.inertia_kg_m2);
  d["rotor_drag_kg_s"] = vectorList(r.body.rotor_drag_kg_s);
  d["com_offset_B_m"] = vectorList(r.com_offset_B_m);
  d["thrust_coeff_N_per_rpm2"] = vectorList(r.thrust_coeff_N_per_rpm2);
  d["motor_gain"] = vectorList(r.motor_gain);
  d["motor_time_constant_s"] = vectorList(r.motor_time_constant_s);
  d["yaw_torque_coeff_m"] = vectorList(r.yaw_torque_coeff_m);
  d["rotor_position_B_m"] = matrixRows(r.rotor_position_B_m.transpose());
  d["rotor_axis_B"] = matrixRows(r.rotor_axis_B.transpose());
  py::dict b;
  b["enabled"] = r.battery.enabled;
  b["initial_soc"] = r.initial_soc;
  b["cell_resistance_ohm"] = r.cell_resistance_ohm;
  b["initial_cell_ocv_V"] = lipoOpenCircuitVoltage(r.initial_soc);
  d["battery"] = b;
  py::dict imu;
  imu["accel_matrix"] = matrixRows(r.imu.accel_matrix);
  imu["gyro_matrix"] = matrixRows(r.imu.gyro_matrix);
  imu["accel_bias_drift_m_s2"] = vectorList(r.imu.accel_bias_m_s2);
  imu["gyro_bias_drift_rad_s"] = vectorList(r.imu.gyro_bias_rad_s);
  imu["temperature_change_K"] = r.imu.temperature_change_K;
  imu["accel_noise_density_m_s2_rtHz"] = r.imu.accel_noise_density_m_s2_rtHz;
  imu["gyro_noise_density_rad_s_rtHz"] = r.imu.gyro_noise_density_rad_s_rtHz;
  d["imu"] = imu;
  return d;
}

}  // namespace

DAPCF_BINDING(20, sim) {
  bindParams<ImuErrorParams>(m, "ImuErrorParams", "Per-flight IMU errors (ICM-42688-P datasheet)");
  bindParams<BatteryProfile>(m, "BatteryProfile", "Battery pack and its voltage sag");
  bindParams<RealisationProfile>(m, "RealisationProfile", "Spreads of the plant around the nominal vehicle");
  m.def("draw_realisation",
        [](const VehicleParams& v, const RealisationProfile& p, std::uint64_t seed) {
          return realisationDict(drawRealisation(v, p, seed));
        },
        py::arg("vehicle"), py::arg("profile"), py::arg("seed"),
        "The plant a flight draws (sim/vehicle_realisation.hpp), as plain values");
  m.def("lipo_open_circuit_voltage", &lipoOpenCircuitVoltage, py::arg("soc"),
        "Open-circuit voltage of one LiPo cell (Chen & Rincón-Mora 2006), V");
  bindParams<ImuParams>(m, "ImuParams");
  bindParams<RotorSpeedParams>(m, "RotorSpeedParams");
  bindParams<OdometryParams>(m, "OdometryParams");
  bindParams<SensorParams>(m, "SensorParams");
  bindParams<SimulatorParams>(m, "SimulatorParams");

  py::class_<EffectOutput>(m, "EffectOutput")
      .def(py::init<>())
      .def_readwrite("delta_thrust_N", &EffectOutput::delta_thrust_N)
      .def_readwrite("force_W", &EffectOutput::force_W)
      .def_readwrite("torque_B", &EffectOutput::torque_B)
      .def_readwrite("v_air_W", &EffectOutput::v_air_W)
      .def_readwrite("drag_gain", &EffectOutput::drag_gain);
  py::class_<ExternalEffect, std::shared_ptr<ExternalEffect>>(m, "ExternalEffect")
      .def("reset", &ExternalEffect::reset, py::arg("seed"))
      .def("evaluate", &ExternalEffect::evaluate, py::arg("t_s"), py::arg("state"), py::arg("dt_s"));
  py::class_<ConstantWrenchEffect, ExternalEffect, std::shared_ptr<ConstantWrenchEffect>>(m, "ConstantWrenchEffect")
      .def(py::init<const Vec3&, const Vec3&, double>(), py::arg("force_W"), py::arg("torque_B") = Vec3::Zero(),
           py::arg("start_time_s") = 0.0);
  py::class_<ConstantWindEffect, ExternalEffect, std::shared_ptr<ConstantWindEffect>>(m, "ConstantWindEffect")
      .def(py::init<const Vec3&>(), py::arg("v_air_W"));

  py::class_<TrueDisturbance>(m, "TrueDisturbance")
      .def_readonly("t_s", &TrueDisturbance::t_s)
      .def_readonly("force_W", &TrueDisturbance::force_W)
      .def_readonly("torque_B", &TrueDisturbance::torque_B)
      .def_readonly("delta_thrust_N", &TrueDisturbance::delta_thrust_N)
      .def_readonly("v_air_W", &TrueDisturbance::v_air_W)
      .def_readonly("parasitic_drag_W", &TrueDisturbance::parasitic_drag_W);
  py::class_<SensorOutputs>(m, "SensorOutputs")
      .def(py::init<>())
      .def_readonly("has_imu", &SensorOutputs::has_imu)
      .def_readonly("has_rotor_speed", &SensorOutputs::has_rotor_speed)
      .def_readonly("has_odometry", &SensorOutputs::has_odometry)
      .def_readonly("imu", &SensorOutputs::imu)
      .def_readonly("rotor_speed", &SensorOutputs::rotor_speed)
      .def_readonly("odometry", &SensorOutputs::odometry);

  py::class_<Simulator>(m, "Simulator", "Steps the model at the physics rate with RK4, effects and sensors")
      .def(py::init<const VehicleParams&, const SimulatorParams&>(), py::arg("vehicle") = VehicleParams{},
           py::arg("params") = SimulatorParams{})
      .def("reset", &Simulator::reset, py::arg("initial"), py::arg("seed") = 0)
      .def("add_effect", &Simulator::addEffect, py::arg("effect"))
      .def("clear_effects", &Simulator::clearEffects)
      .def("set_rotor_command", &Simulator::setRotorCommand, py::arg("thrust_N"))
      .def("step", [](Simulator& s) { return s.step(nullptr); })
      .def("step_with_sensors",
           [](Simulator& s) {
             SensorOutputs out;
             const Status st = s.step(&out);
             return py::make_tuple(st, out);
           })
      .def("run_open_loop", &runOpenLoop, py::arg("commands"), py::arg("steps_per_command"),
           py::arg("every_step") = false)
      .def_property_readonly("time", &Simulator::time)
      .def_property_readonly("dt", &Simulator::dt)
      .def_property_readonly("state", &Simulator::state)
      .def_property_readonly("rotor_command", &Simulator::rotorCommand)
      .def_property_readonly("true_disturbance", &Simulator::trueDisturbance)
      .def_property_readonly("true_acceleration", &Simulator::trueAcceleration)
      .def_property_readonly("realisation", [](const Simulator& s) { return realisationDict(s.realisation()); },
                             "the plant drawn at the last reset")
      .def_property_readonly("battery_soc", [](const Simulator& s) { return s.battery().soc(); })
      .def_property_readonly("battery_cell_voltage_V", [](const Simulator& s) { return s.battery().cellVoltageV(); })
      .def_property_readonly("battery_current_A", [](const Simulator& s) { return s.battery().currentA(); });
}
