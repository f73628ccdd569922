// dapcf._core: runtime layer (flight parameters, the flying system, its recorder).
#include <pybind11/numpy.h>

#include "dapcf/runtime/flight_system.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {

template <int N>
py::array_t<double> column(const std::vector<TelemetryRecord>& recs,
                           Eigen::Matrix<double, N, 1> TelemetryRecord::*field) {
  py::array_t<double> a({static_cast<py::ssize_t>(recs.size()), static_cast<py::ssize_t>(N)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < recs.size(); ++i)
    for (int j = 0; j < N; ++j) v(i, j) = (recs[i].*field)(j);
  return a;
}

template <typename T>
py::array_t<T> scalar(const std::vector<TelemetryRecord>& recs, T TelemetryRecord::*field) {
  py::array_t<T> a(static_cast<py::ssize_t>(recs.size()));
  auto v = a.template mutable_unchecked<1>();
  for (std::size_t i = 0; i < recs.size(); ++i) v(i) = recs[i].*field;
  return a;
}

// Telemetry as a dict of numpy arrays (one row per record).
py::dict telemetryArrays(const std::vector<TelemetryRecord>& r) {
  py::dict d;
  d["t_s"] = scalar(r, &TelemetryRecord::t_s);
  d["phase"] = scalar(r, &TelemetryRecord::phase);
  d["p_true"] = column(r, &TelemetryRecord::p_true);
  d["v_true"] = column(r, &TelemetryRecord::v_true);
  d["w_true"] = column(r, &TelemetryRecord::w_true);
  d["q_true"] = column(r, &TelemetryRecord::q_true);
  d["f_true_W"] = column(r, &TelemetryRecord::f_true_W);
  d["tau_true_B"] = column(r, &TelemetryRecord::tau_true_B);
  d["clearance_m"] = scalar(r, &TelemetryRecord::clearance_m);
  d["p_est"] = column(r, &TelemetryRecord::p_est);
  d["v_est"] = column(r, &TelemetryRecord::v_est);
  d["q_est"] = column(r, &TelemetryRecord::q_est);
  d["p_ref"] = column(r, &TelemetryRecord::p_ref);
  d["v_ref"] = column(r, &TelemetryRecord::v_ref);
  d["a_ref"] = column(r, &TelemetryRecord::a_ref);
  d["f_hat_W"] = column(r, &TelemetryRecord::f_hat_W);
  d["tau_hat_B"] = column(r, &TelemetryRecord::tau_hat_B);
  d["intensity"] = scalar(r, &TelemetryRecord::intensity);
  d["peak_intensity"] = scalar(r, &TelemetryRecord::peak_intensity);
  d["v_max_m_s"] = scalar(r, &TelemetryRecord::v_max_m_s);
  d["tunnel_s_m"] = scalar(r, &TelemetryRecord::tunnel_s_m);
  d["thrust_cmd_N"] = column(r, &TelemetryRecord::thrust_cmd_N);
  d["rpm_cmd"] = column(r, &TelemetryRecord::rpm_cmd);
  d["w_des_B"] = column(r, &TelemetryRecord::w_des_B);
  d["collective_N"] = scalar(r, &TelemetryRecord::collective_N);
  d["mpc_solve_ms"] = scalar(r, &TelemetryRecord::mpc_solve_ms);
  d["mpc_status"] = scalar(r, &TelemetryRecord::mpc_status);
  d["mpc_iterations"] = scalar(r, &TelemetryRecord::mpc_iterations);
  d["controller"] = scalar(r, &TelemetryRecord::controller);
  return d;
}

py::array_t<double> points(const std::vector<Vec3>& pts) {
  py::array_t<double> a({static_cast<py::ssize_t>(pts.size()), py::ssize_t(3)});
  auto v = a.mutable_unchecked<2>();
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (int j = 0; j < 3; ++j) v(i, j) = pts[i](j);
  return a;
}

py::list planList(const std::vector<PlanRecord>& plans) {
  py::list out;
  for (const auto& p : plans) {
    py::dict d;
    d["t_s"] = p.t_s;
    d["event"] = p.event;
    d["pieces"] = p.pieces;
    d["duration_s"] = p.duration_s;
    d["v_limit_m_s"] = p.v_limit_m_s;
    d["path_W"] = points(p.path_W);
    d["via_points_W"] = points(p.via_points_W);
    out.append(d);
  }
  return out;
}

py::list eventList(const std::vector<EventRecord>& events) {
  py::list out;
  for (const auto& e : events) out.append(py::make_tuple(e.t_s, e.source, e.text));
  return out;
}

py::list mapList(const std::vector<MapRecord>& maps) {
  py::list out;
  for (const auto& m : maps) out.append(py::make_tuple(m.t_s, points(m.occupied_W)));
  return out;
}

}  // namespace

DAPCF_BINDING(80, runtime) {
  py::enum_<ClockMode>(m, "ClockMode").value("lockstep", ClockMode::kLockstep).value("realtime", ClockMode::kRealTime);
  py::enum_<ControllerKind>(m, "ControllerKind")
      .value("mdnmpc_indi", ControllerKind::kMdnmpcIndi)
      .value("mdnmpc", ControllerKind::kMdnmpc);
  py::enum_<SpeedPolicy>(m, "SpeedPolicy").value("adaptive", SpeedPolicy::kAdaptive).value("fixed", SpeedPolicy::kFixed);
  py::enum_<MissionKind>(m, "MissionKind").value("tunnel", MissionKind::kTunnel).value("trajectory", MissionKind::kTrajectory);
  py::enum_<MissionPhase>(m, "MissionPhase")
      .value("takeoff", MissionPhase::kTakeoff)
      .value("approach", MissionPhase::kApproach)
      .value("traverse", MissionPhase::kTraverse)
      .value("exit", MissionPhase::kExit)
      .value("hover", MissionPhase::kHover)
      .value("land", MissionPhase::kLand)
      .value("landed", MissionPhase::kLanded)
      .value("hold", MissionPhase::kHold)
      .value("emergency", MissionPhase::kEmergency)
      .value("aborted", MissionPhase::kAborted)
      .value("trajectory", MissionPhase::kTrajectory);

  py::class_<GeometricControllerParams>(m, "GeometricControllerParams")
      .def(py::init<>())
      .def_readwrite("position_gain_1_s2", &GeometricControllerParams::position_gain_1_s2)
      .def_readwrite("velocity_gain_1_s", &GeometricControllerParams::velocity_gain_1_s)
      .def_readwrite("attitude_gain_1_s", &GeometricControllerParams::attitude_gain_1_s)
      .def_readwrite("max_tilt_rad", &GeometricControllerParams::max_tilt_rad)
      .def_readwrite("pass_through_rate_gain_1_s", &GeometricControllerParams::pass_through_rate_gain_1_s)
      .def("validate", &GeometricControllerParams::validate);
  py::class_<LoopRates>(m, "LoopRates")
      .def(py::init<>())
      .def_readwrite("vehicle_hz", &LoopRates::vehicle_hz)
      .def_readwrite("inner_hz", &LoopRates::inner_hz)
      .def_readwrite("mpc_hz", &LoopRates::mpc_hz)
      .def_readwrite("risk_hz", &LoopRates::risk_hz)
      .def_readwrite("supervisor_hz", &LoopRates::supervisor_hz)
      .def_readwrite("planner_hz", &LoopRates::planner_hz)
      .def_readwrite("mapping_hz", &LoopRates::mapping_hz)
      .def("validate", &LoopRates::validate);
  py::class_<FaultParams>(m, "FaultParams")
      .def(py::init<>())
      .def_readwrite("planner_failure_after_s", &FaultParams::planner_failure_after_s)
      .def_readwrite("odometry_nan_after_s", &FaultParams::odometry_nan_after_s)
      .def("validate", &FaultParams::validate);
  py::class_<MissionParams>(m, "MissionParams")
      .def(py::init<>())
      .def_readwrite("kind", &MissionParams::kind)
      .def_readwrite("start_before_entry_m", &MissionParams::start_before_entry_m)
      .def_readwrite("goal_beyond_exit_m", &MissionParams::goal_beyond_exit_m)
      .def_readwrite("takeoff_height_m", &MissionParams::takeoff_height_m)
      .def_readwrite("takeoff_speed_m_s", &MissionParams::takeoff_speed_m_s)
      .def_readwrite("initial_free_half_width_m", &MissionParams::initial_free_half_width_m)
      .def_readwrite("hover_time_s", &MissionParams::hover_time_s)
      .def_readwrite("land_speed_m_s", &MissionParams::land_speed_m_s)
      .def_readwrite("touchdown_speed_m_s", &MissionParams::touchdown_speed_m_s)
      .def_readwrite("goal_tolerance_m", &MissionParams::goal_tolerance_m)
      .def_readwrite("settle_tolerance_m", &MissionParams::settle_tolerance_m)
      .def_readwrite("hold_timeout_s", &MissionParams::hold_timeout_s)
      .def_readwrite("max_duration_s", &MissionParams::max_duration_s)
      .def_readwrite("geofence_margin_m", &MissionParams::geofence_margin_m)
      .def_readwrite("collision_stop_margin_m", &MissionParams::collision_stop_margin_m)
      .def_readwrite("odometry_timeout_s", &MissionParams::odometry_timeout_s)
      .def_readwrite("imu_timeout_s", &MissionParams::imu_timeout_s)
      .def_readwrite("rotor_speed_timeout_s", &MissionParams::rotor_speed_timeout_s)
      .def_readwrite("emergency_descent_thrust_ratio", &MissionParams::emergency_descent_thrust_ratio)
      .def_readwrite("mpc_fail_limit", &MissionParams::mpc_fail_limit)
      .def("validate", &MissionParams::validate);
  py::class_<SimulatedVehicleParams>(m, "SimulatedVehicleParams")
      .def(py::init<>())
      .def_readwrite("simulator", &SimulatedVehicleParams::simulator)
      .def_readwrite("aero", &SimulatedVehicleParams::aero)
      .def_readwrite("aero_enabled", &SimulatedVehicleParams::aero_enabled)
      .def_readwrite("lidar", &SimulatedVehicleParams::lidar)
      .def_readwrite("lidar_enabled", &SimulatedVehicleParams::lidar_enabled)
      .def_readwrite("collision", &SimulatedVehicleParams::collision)
      .def("validate", &SimulatedVehicleParams::validate);
  py::class_<TunnelGeofenceParams>(m, "TunnelGeofenceParams")
      .def(py::init<>())
      .def_readwrite("approach_length_m", &TunnelGeofenceParams::approach_length_m)
      .def_readwrite("exit_length_m", &TunnelGeofenceParams::exit_length_m)
      .def_readwrite("zone_half_width_m", &TunnelGeofenceParams::zone_half_width_m)
      .def_readwrite("zone_height_m", &TunnelGeofenceParams::zone_height_m)
      .def_readwrite("wall_margin_m", &TunnelGeofenceParams::wall_margin_m)
      .def("validate", &TunnelGeofenceParams::validate);
  py::class_<TunnelGeofence>(m, "TunnelGeofence", "A tunnel mission's flight volume (signed slack, positive inside)")
      .def(py::init<std::shared_ptr<const World>, const TunnelGeofenceParams&>(), py::arg("world"),
           py::arg("params") = TunnelGeofenceParams())
      .def("slack", &TunnelGeofence::slack, py::arg("p_W"))
      .def("inside", &TunnelGeofence::inside, py::arg("p_W"));
  m.def(
      "restrict_map_to_geofence",
      [](OccupancyMap& map, const TunnelGeofence& fence) {
        map.setRegion([&fence](const Vec3& q) { return fence.inside(q); });
      },
      py::arg("map"), py::arg("fence"), py::keep_alive<1, 2>(),
      "Scans update only the voxels inside the geofence (as flights do, FlightParams.map_geofence_only)");
  py::class_<FlightParams>(m, "FlightParams", "Everything one flight needs besides the world")
      .def(py::init<>())
      .def_readwrite("controller", &FlightParams::controller)
      .def_readwrite("speed_policy", &FlightParams::speed_policy)
      .def_readwrite("fixed_speed_m_s", &FlightParams::fixed_speed_m_s)
      .def_readwrite("clock", &FlightParams::clock)
      .def_readwrite("seed", &FlightParams::seed)
      .def_readwrite("realtime_priority", &FlightParams::realtime_priority)
      .def_readwrite("rates", &FlightParams::rates)
      .def_readwrite("vehicle", &FlightParams::vehicle)
      .def_readwrite("sim", &FlightParams::sim)
      .def_readwrite("observer", &FlightParams::observer)
      .def_readwrite("indi", &FlightParams::indi)
      .def_readwrite("mpc", &FlightParams::mpc)
      .def_readwrite("fallback", &FlightParams::fallback)
      .def_readwrite("speed", &FlightParams::speed)
      .def_readwrite("planner", &FlightParams::planner)
      .def_readwrite("map", &FlightParams::map)
      .def_readwrite("map_bounds_from_world", &FlightParams::map_bounds_from_world)
      .def_readwrite("map_margin_m", &FlightParams::map_margin_m)
      .def_readwrite("geofence_enabled", &FlightParams::geofence_enabled)
      .def_readwrite("map_geofence_only", &FlightParams::map_geofence_only)
      .def_readwrite("geofence", &FlightParams::geofence)
      .def_readwrite("mission", &FlightParams::mission)
      .def_readwrite("faults", &FlightParams::faults)
      .def("validate", &FlightParams::validate);

  py::class_<LoopSummary>(m, "LoopSummary")
      .def_readonly("name", &LoopSummary::name)
      .def_readonly("steps", &LoopSummary::steps)
      .def_readonly("deadline_misses", &LoopSummary::deadline_misses)
      .def_readonly("mean_latency_ms", &LoopSummary::mean_latency_ms)
      .def_readonly("max_latency_ms", &LoopSummary::max_latency_ms);
  py::class_<FlightSummary>(m, "FlightSummary")
      .def_readonly("success", &FlightSummary::success)
      .def_readonly("collided", &FlightSummary::collided)
      .def_readonly("reached_goal", &FlightSummary::reached_goal)
      .def_readonly("aborted", &FlightSummary::aborted)
      .def_readonly("reason", &FlightSummary::reason)
      .def_readonly("duration_s", &FlightSummary::duration_s)
      .def_readonly("avg_speed_m_s", &FlightSummary::avg_speed_m_s)
      .def_readonly("max_speed_m_s", &FlightSummary::max_speed_m_s)
      .def_readonly("avg_disturbance", &FlightSummary::avg_disturbance)
      .def_readonly("min_clearance_m", &FlightSummary::min_clearance_m)
      .def_readonly("tracking_rmse_m", &FlightSummary::tracking_rmse_m)
      .def_readonly("max_tracking_error_m", &FlightSummary::max_tracking_error_m)
      .def_readonly("max_velocity_error_m_s", &FlightSummary::max_velocity_error_m_s)
      .def_readonly("deadline_misses", &FlightSummary::deadline_misses)
      .def_readonly("realtime_factor", &FlightSummary::realtime_factor)
      .def_readonly("flight_time_s", &FlightSummary::flight_time_s)
      .def_readonly("wall_time_s", &FlightSummary::wall_time_s)
      .def_readonly("replans", &FlightSummary::replans)
      .def_readonly("loops", &FlightSummary::loops);

  py::class_<VehicleInterface, std::shared_ptr<VehicleInterface>>(m, "VehicleInterface",
                                                                  "A vehicle the runtime flies (simulator or MAVLink)");
  py::class_<FlightSystem>(m, "FlightSystem", "One mission: every component in fixed-rate loops")
      .def(py::init([](std::shared_ptr<World> w, const FlightParams& p) { return new FlightSystem(w, p); }),
           py::arg("world"), py::arg("params"))
      .def(py::init([](std::shared_ptr<World> w, const FlightParams& p, std::shared_ptr<VehicleInterface> v) {
             return new FlightSystem(w, p, std::move(v));
           }),
           py::arg("world"), py::arg("params"), py::arg("vehicle"))
      .def("set_trajectory", &FlightSystem::setTrajectory, py::arg("trajectory"))
      .def("add_effect", &FlightSystem::addEffect, py::arg("effect"))
      .def("run", &FlightSystem::run, py::call_guard<py::gil_scoped_release>())
      .def("start", &FlightSystem::start)
      .def_property_readonly("finished", &FlightSystem::finished)
      .def("wait", &FlightSystem::wait, py::call_guard<py::gil_scoped_release>())
      .def("request_stop", &FlightSystem::requestStop)
      .def("drain_telemetry", [](FlightSystem& f) { return telemetryArrays(f.recorder().drainTelemetry()); })
      .def("telemetry_history", [](FlightSystem& f) { return telemetryArrays(f.recorder().telemetryHistory()); })
      .def("drain_events", [](FlightSystem& f) { return eventList(f.recorder().drainEvents()); })
      .def("event_history", [](FlightSystem& f) { return eventList(f.recorder().eventHistory()); })
      .def("drain_plans", [](FlightSystem& f) { return planList(f.recorder().drainPlans()); })
      .def("drain_maps", [](FlightSystem& f) { return mapList(f.recorder().drainMaps()); })
      .def("map_points", [](const FlightSystem& f) { return points(f.mapPoints()); })
      .def_property_readonly("start_W", [](const FlightSystem& f) { return f.geometry().start_W; })
      .def_property_readonly("takeoff_W", [](const FlightSystem& f) { return f.geometry().ground_start_W; })
      .def_property_readonly("goal_W", [](const FlightSystem& f) { return f.geometry().goal_W; });
}
