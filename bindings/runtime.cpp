// dapcf._core: runtime layer (flight parameters, the flying system, its recorder).
#include <pybind11/numpy.h>

#include <cmath>

#include "dapcf/core/error.hpp"
#include "dapcf/runtime/flight_system.hpp"
#include "params_binding.hpp"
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
  d["position_std_max_m"] = scalar(r, &TelemetryRecord::position_std_max_m);
  d["degenerate_directions"] = scalar(r, &TelemetryRecord::degenerate_directions);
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
  d["rate_loop_status"] = scalar(r, &TelemetryRecord::rate_loop_status);
  d["vehicle_status"] = scalar(r, &TelemetryRecord::vehicle_status);
  d["map_distance_m"] = scalar(r, &TelemetryRecord::map_distance_m);
  return d;
}

// Telemetry arrays (as telemetryArrays returns them; missing keys stay NaN) back to records,
// for summarize() on flights flown outside the flight system (baselines).
std::vector<TelemetryRecord> recordsFrom(const py::dict& d) {
  const auto t = d["t_s"].cast<py::array_t<double, py::array::forcecast>>();
  const std::size_t n = static_cast<std::size_t>(t.size());
  std::vector<TelemetryRecord> recs(n);
  auto vec3 = [&](const char* key, Vec3 TelemetryRecord::*field) {
    if (!d.contains(key)) return;
    const auto a = d[key].cast<py::array_t<double, py::array::forcecast>>();
    if (a.ndim() != 2 || static_cast<std::size_t>(a.shape(0)) != n || a.shape(1) != 3)
      throw ConfigError(key, "must be an (N, 3) array with one row per t_s");
    auto v = a.unchecked<2>();
    for (std::size_t i = 0; i < n; ++i) recs[i].*field = Vec3(v(i, 0), v(i, 1), v(i, 2));
  };
  auto scalar = [&](const char* key, double TelemetryRecord::*field) {
    if (!d.contains(key)) return;
    const auto a = d[key].cast<py::array_t<double, py::array::forcecast>>();
    if (static_cast<std::size_t>(a.size()) != n) throw ConfigError(key, "must have one value per t_s");
    auto v = a.unchecked<1>();
    for (std::size_t i = 0; i < n; ++i) recs[i].*field = v(i);
  };
  scalar("t_s", &TelemetryRecord::t_s);
  scalar("tunnel_s_m", &TelemetryRecord::tunnel_s_m);
  scalar("intensity", &TelemetryRecord::intensity);
  scalar("v_max_m_s", &TelemetryRecord::v_max_m_s);
  scalar("clearance_m", &TelemetryRecord::clearance_m);
  scalar("map_distance_m", &TelemetryRecord::map_distance_m);
  vec3("p_true", &TelemetryRecord::p_true);
  vec3("p_est", &TelemetryRecord::p_est);
  vec3("v_true", &TelemetryRecord::v_true);
  vec3("p_ref", &TelemetryRecord::p_ref);
  vec3("v_ref", &TelemetryRecord::v_ref);
  if (d.contains("degenerate_directions")) {
    const auto a = d["degenerate_directions"].cast<py::array_t<int, py::array::forcecast>>();
    if (static_cast<std::size_t>(a.size()) != n) throw ConfigError("degenerate_directions", "must have one value per t_s");
    auto v = a.unchecked<1>();
    for (std::size_t i = 0; i < n; ++i) recs[i].degenerate_directions = v(i);
  }
  const int flying = static_cast<int>(MissionPhase::kTraverse);
  if (d.contains("phase")) {
    const auto a = d["phase"].cast<py::array_t<int, py::array::forcecast>>();
    if (static_cast<std::size_t>(a.size()) != n) throw ConfigError("phase", "must have one value per t_s");
    auto v = a.unchecked<1>();
    for (std::size_t i = 0; i < n; ++i) recs[i].phase = v(i);
  } else {
    for (auto& r : recs) r.phase = flying;
  }
  return recs;
}

py::dict metricsDict(const FlightMetrics& m) {
  py::dict d;
  auto opt = [](double x) -> py::object { return std::isfinite(x) ? py::object(py::float_(x)) : py::object(py::none()); };
  d["traversed"] = m.traversed;
  d["t_entry_s"] = opt(m.t_entry_s);
  d["t_exit_s"] = opt(m.t_exit_s);
  d["duration_s"] = opt(m.duration_s);
  d["avg_speed_m_s"] = opt(m.avg_speed_m_s);
  d["max_speed_m_s"] = opt(m.max_speed_m_s);
  d["avg_disturbance"] = opt(m.avg_disturbance);
  d["v_max_min_m_s"] = opt(m.v_max_min_m_s);
  d["v_max_mean_m_s"] = opt(m.v_max_mean_m_s);
  d["min_clearance_m"] = opt(m.min_clearance_m);
  d["min_clearance_outside_m"] = opt(m.min_clearance_outside_m);
  d["min_map_distance_m"] = opt(m.min_map_distance_m);
  d["tracking_rmse_m"] = opt(m.tracking_rmse_m);
  d["mean_tracking_error_m"] = opt(m.mean_tracking_error_m);
  d["std_tracking_error_m"] = opt(m.std_tracking_error_m);
  d["max_tracking_error_m"] = opt(m.max_tracking_error_m);
  d["max_velocity_error_m_s"] = opt(m.max_velocity_error_m_s);
  d["lateral_error_rms_m"] = opt(m.lateral_error_rms_m);
  d["lateral_error_max_m"] = opt(m.lateral_error_max_m);
  d["vertical_error_rms_m"] = opt(m.vertical_error_rms_m);
  d["vertical_error_max_m"] = opt(m.vertical_error_max_m);
  d["time_to_exit_s"] = opt(m.time_to_exit_s);
  d["tracked_samples"] = m.tracked_samples;
  d["odometry_error_rms_m"] = opt(m.odometry_error_rms_m);
  d["odometry_error_max_m"] = opt(m.odometry_error_max_m);
  d["degenerate_time_fraction"] = opt(m.degenerate_time_fraction);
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
      .value("mdnmpc", ControllerKind::kMdnmpc)
      .value("mdnmpc_integral", ControllerKind::kMdnmpcIntegral)
      .value("se3", ControllerKind::kSe3)
      .value("se3_integral", ControllerKind::kSe3Integral)
      .value("pid_cascade", ControllerKind::kPidCascade);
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

  bindParams<GeometricControllerParams>(m, "GeometricControllerParams");
  bindParams<PidCascadeParams>(m, "PidCascadeParams", "PX4-structured cascaded PID baseline (control/pid_cascade.hpp)");
  bindParams<PositionIntegratorParams>(m, "PositionIntegratorParams", "integral action on the position error (control/position_integrator.hpp)");
  bindParams<EmergencyDescentParams>(m, "EmergencyDescentParams");
  bindParams<LoopRates>(m, "LoopRates");
  bindParams<FaultParams>(m, "FaultParams");
  py::enum_<NoPassageAction>(m, "NoPassageAction")
      .value("land", NoPassageAction::kLand)
      .value("return", NoPassageAction::kReturn);
  bindParams<MissionParams>(m, "MissionParams");
  py::enum_<OdometrySource>(m, "OdometrySource")
      .value("truth_noise", OdometrySource::kTruthNoise)
      .value("lio", OdometrySource::kLio);
  bindParams<SimulatedVehicleParams>(m, "SimulatedVehicleParams");
  bindParams<TunnelGeofenceParams>(m, "TunnelGeofenceParams");
  py::class_<TunnelGeofence>(m, "TunnelGeofence", "A tunnel mission's flight volume (signed slack, positive inside)")
      .def(py::init([](const World& w, const TunnelGeofenceParams& p) {
             if (!w.hasTunnel()) throw ConfigError("geofence", "needs a tunnel world");
             return new TunnelGeofence(w.sharedCorridor(), p);
           }),
           py::arg("world"), py::arg("params") = TunnelGeofenceParams())
      .def(py::init<std::shared_ptr<const Corridor>, const TunnelGeofenceParams&>(), py::arg("corridor"),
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
  bindParams<FlightParams>(m, "FlightParams", "Everything one flight needs besides the world");

  m.def(
      "summarize_flight",
      [](const py::dict& telemetry, bool tunnel, double tunnel_length_m, double t0_s, double t1_s) {
        MetricsWindow w;
        w.tunnel = tunnel;
        w.tunnel_length_m = tunnel_length_m;
        w.t0_s = t0_s;
        w.t1_s = t1_s;
        return metricsDict(summarize(recordsFrom(telemetry), w));
      },
      py::arg("telemetry"), py::arg("tunnel"), py::arg("tunnel_length_m") = kNaN, py::arg("t0_s") = kNaN,
      py::arg("t1_s") = kNaN,
      "The flight's figures from telemetry arrays (flight_metrics.hpp): the one implementation the flight "
      "summary, the experiments and the baselines share");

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
      .def_readonly("refused", &FlightSummary::refused)
      .def_readonly("reason", &FlightSummary::reason)
      .def_readonly("duration_s", &FlightSummary::duration_s)
      .def_readonly("avg_speed_m_s", &FlightSummary::avg_speed_m_s)
      .def_readonly("max_speed_m_s", &FlightSummary::max_speed_m_s)
      .def_readonly("avg_disturbance", &FlightSummary::avg_disturbance)
      .def_readonly("v_max_min_m_s", &FlightSummary::v_max_min_m_s)
      .def_readonly("v_max_mean_m_s", &FlightSummary::v_max_mean_m_s)
      .def_readonly("min_clearance_m", &FlightSummary::min_clearance_m)
      .def_readonly("min_clearance_outside_m", &FlightSummary::min_clearance_outside_m)
      .def_readonly("min_map_distance_m", &FlightSummary::min_map_distance_m)
      .def_readonly("tracking_rmse_m", &FlightSummary::tracking_rmse_m)
      .def_readonly("max_tracking_error_m", &FlightSummary::max_tracking_error_m)
      .def_readonly("max_velocity_error_m_s", &FlightSummary::max_velocity_error_m_s)
      .def_readonly("lateral_error_rms_m", &FlightSummary::lateral_error_rms_m)
      .def_readonly("lateral_error_max_m", &FlightSummary::lateral_error_max_m)
      .def_readonly("vertical_error_rms_m", &FlightSummary::vertical_error_rms_m)
      .def_readonly("vertical_error_max_m", &FlightSummary::vertical_error_max_m)
      .def_readonly("time_to_exit_s", &FlightSummary::time_to_exit_s)
      .def_readonly("odometry_error_rms_m", &FlightSummary::odometry_error_rms_m)
      .def_readonly("odometry_error_max_m", &FlightSummary::odometry_error_max_m)
      .def_readonly("degenerate_time_fraction", &FlightSummary::degenerate_time_fraction)
      .def_readonly("deadline_misses", &FlightSummary::deadline_misses)
      .def_readonly("realtime_factor", &FlightSummary::realtime_factor)
      .def_readonly("flight_time_s", &FlightSummary::flight_time_s)
      .def_readonly("wall_time_s", &FlightSummary::wall_time_s)
      .def_readonly("replans", &FlightSummary::replans)
      .def_readonly("loops", &FlightSummary::loops);

  py::class_<VehicleInterface, std::shared_ptr<VehicleInterface>>(m, "VehicleInterface",
                                                                  "A vehicle the runtime flies (simulator or MAVLink)");
  py::class_<FlightSite>(m, "FlightSite", "Where a flight happens: name, corridor, map bounds")
      .def(py::init<>())
      .def_readwrite("name", &FlightSite::name)
      .def_readwrite("corridor", &FlightSite::corridor)
      .def_readwrite("bounds_min_W", &FlightSite::bounds_min_W)
      .def_readwrite("bounds_max_W", &FlightSite::bounds_max_W)
      .def_static("from_corridor", &FlightSite::fromCorridor, py::arg("corridor"), py::arg("name"),
                  "A site from its corridor (a tunnel file read by dapcf.tunnels.load_corridor)");
  py::class_<FlightSystem>(m, "FlightSystem", "One mission: every component in fixed-rate loops")
      .def(py::init([](const FlightSite& s, const FlightParams& p, std::shared_ptr<VehicleInterface> v) {
             return new FlightSystem(s, p, std::move(v));
           }),
           py::arg("site"), py::arg("params"), py::arg("vehicle"))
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
