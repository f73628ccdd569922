// dapcf._core: the vehicle link. ExternalVehicle is the runtime side of a MAVLink
// vehicle; CompanionLink feeds it from its own C++ threads (python/dapcf/link.py sets it up);
// MavlinkSimVehicle serves a SimulatedVehicle as a MAVLink vehicle (python/dapcf/vehicle.py).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>

#include <cstring>
#include <optional>
#include <vector>

#include "dapcf/core/error.hpp"
#include "dapcf/link/companion_link.hpp"
#include "dapcf/link/external_vehicle.hpp"
#include "dapcf/link/link_protocol.hpp"
#include "dapcf/link/mavlink_sim_vehicle.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"
#include "params_binding.hpp"
#include "registry.hpp"

namespace py = pybind11;
using namespace dapcf;

namespace {

// What SimulatedVehicle::step produced over one batch of physics ticks.
struct Batch {
  std::vector<double> imu;   // rows: t, f_B(3), w_B(3)
  std::vector<double> rpm;   // rows: t, rpm(4)
  std::vector<double> odom;  // rows: t, p(3), q(4), v(3), w(3)
  std::vector<std::pair<double, Eigen::Matrix3Xd>> scans;
  VehicleFeedback last;
  int steps = 0;
  Status status = Status::kOk;
};

py::array_t<double> rows(const std::vector<double>& v, int width) {
  const auto n = static_cast<py::ssize_t>(v.size() / width);
  py::array_t<double> a({n, static_cast<py::ssize_t>(width)});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

Batch runBatch(SimulatedVehicle& sv, double t_end_s, int max_steps) {
  Batch b;
  const double dt = sv.simulator().dt();
  VehicleFeedback fb;
  while (b.steps < max_steps && sv.simulator().time() + 0.5 * dt < t_end_s) {
    const double t = sv.simulator().time() + dt;
    const Status st = sv.step(t, &fb);
    if (st != Status::kOk) b.status = st;
    ++b.steps;
    const SensorOutputs& s = fb.sensors;
    if (s.has_imu) {
      b.imu.push_back(s.imu.t_s);
      for (int i = 0; i < 3; ++i) b.imu.push_back(s.imu.specific_force_B(i));
      for (int i = 0; i < 3; ++i) b.imu.push_back(s.imu.gyro_B(i));
    }
    if (s.has_rotor_speed) {
      b.rpm.push_back(s.rotor_speed.t_s);
      for (int i = 0; i < 4; ++i) b.rpm.push_back(s.rotor_speed.rpm(i));
    }
    if (s.has_odometry) {
      const OdometrySample& o = s.odometry;
      b.odom.push_back(o.t_s);
      for (int i = 0; i < 3; ++i) b.odom.push_back(o.p_W(i));
      for (int i = 0; i < 4; ++i) b.odom.push_back(o.q_WB(i));
      for (int i = 0; i < 3; ++i) b.odom.push_back(o.v_W(i));
      for (int i = 0; i < 3; ++i) b.odom.push_back(o.w_B(i));
    }
    if (fb.has_scan) {
      const LidarScan& sc = sv.lastScan();
      b.scans.emplace_back(sc.t_s, sc.points_B.leftCols(sc.count));
    }
    b.last = fb;
  }
  return b;
}

// bytes (32) or None → the signing key.
std::optional<SigningKey> toKey(const py::object& o) {
  if (o.is_none()) return std::nullopt;
  const std::string b = o.cast<py::bytes>();
  if (b.size() != 32) throw ConfigError("key", "signing key must be 32 bytes, got " + std::to_string(b.size()));
  SigningKey k;
  std::memcpy(k.data(), b.data(), 32);
  return k;
}

py::list eventList(const std::vector<LinkEvent>& ev) {
  py::list out;
  for (const auto& e : ev) out.append(py::make_tuple(e.t_mono_s, e.text));
  return out;
}

py::dict countersDict(const LinkCounters& c) {
  py::dict d;
  d["rx_datagrams"] = c.rx_datagrams;
  d["rx_packets"] = c.rx_packets;
  d["malformed"] = c.malformed;
  d["truncated"] = c.truncated;
  d["rejected_signature"] = c.rejected_signature;
  d["rejected_unsigned"] = c.rejected_unsigned;
  d["unknown"] = c.unknown;
  d["foreign"] = c.foreign;
  d["tx_packets"] = c.tx_packets;
  d["tx_errors"] = c.tx_errors;
  return d;
}

}  // namespace

DAPCF_BINDING(85, link) {
  bindParams<ExternalVehicleParams>(m, "ExternalVehicleParams");
  py::class_<ExternalVehicleStats>(m, "ExternalVehicleStats")
      .def_readonly("imu_pushed", &ExternalVehicleStats::imu_pushed)
      .def_readonly("rotor_speed_pushed", &ExternalVehicleStats::rotor_speed_pushed)
      .def_readonly("odometry_pushed", &ExternalVehicleStats::odometry_pushed)
      .def_readonly("scans_pushed", &ExternalVehicleStats::scans_pushed)
      .def_readonly("rejected_nonfinite", &ExternalVehicleStats::rejected_nonfinite)
      .def_readonly("rejected_future", &ExternalVehicleStats::rejected_future)
      .def_readonly("dropped_full", &ExternalVehicleStats::dropped_full)
      .def_readonly("commands", &ExternalVehicleStats::commands)
      .def_readonly("epoch_monotonic_s", &ExternalVehicleStats::epoch_monotonic_s);

  py::class_<ExternalVehicle, VehicleInterface, std::shared_ptr<ExternalVehicle>>(
      m, "ExternalVehicle", "A vehicle fed by the MAVLink link thread (stamps: host monotonic seconds)")
      .def(py::init([](const ExternalVehicleParams& p, py::object clock) {
             if (clock.is_none()) return std::make_shared<ExternalVehicle>(p);
             auto fn = clock.cast<std::function<double()>>();
             // The clock is called from the vehicle loop (no GIL held there).
             return std::make_shared<ExternalVehicle>(p, [fn]() {
               py::gil_scoped_acquire gil;
               return fn();
             });
           }),
           py::arg("params") = ExternalVehicleParams{}, py::arg("clock") = py::none())
      .def("push_imu",
           [](ExternalVehicle& v, double t, const Vec3& f_B, const Vec3& w_B) {
             ImuSample s;
             s.t_s = t;
             s.specific_force_B = f_B;
             s.gyro_B = w_B;
             return v.pushImu(s);
           },
           py::arg("t_s"), py::arg("specific_force_B"), py::arg("gyro_B"))
      .def("push_rotor_speed",
           [](ExternalVehicle& v, double t, const Vec4& rpm) {
             RotorSpeedSample s;
             s.t_s = t;
             s.rpm = rpm;
             return v.pushRotorSpeed(s);
           },
           py::arg("t_s"), py::arg("rpm"))
      .def("push_odometry",
           [](ExternalVehicle& v, double t, const Vec3& p, const Vec4& q, const Vec3& vel, const Vec3& w) {
             OdometrySample s;
             s.t_s = t;
             s.p_W = p;
             s.q_WB = q;
             s.v_W = vel;
             s.w_B = w;
             return v.pushOdometry(s);
           },
           py::arg("t_s"), py::arg("p_W"), py::arg("q_WB"), py::arg("v_W"), py::arg("w_B"))
      .def("push_scan",
           [](ExternalVehicle& v, double t, const Eigen::Ref<const Eigen::Matrix3Xd>& pts) { return v.pushScan(t, pts); },
           py::arg("t_s"), py::arg("points_B"), "points_B: 3×N body-frame points from the sensor origin")
      .def("latest_command",
           [](const ExternalVehicle& v) {
             RotorCommand c;
             const auto seq = v.latestCommand(&c);
             return py::make_tuple(seq, c.t_s, c.thrust_N, c.rpm);
           },
           "(sequence, t_s, thrust_N, rpm); sequence 0: none yet")
      .def("wait_command",
           [](const ExternalVehicle& v, std::uint64_t after, double timeout_s) {
             RotorCommand c;
             std::uint64_t seq;
             {
               py::gil_scoped_release nogil;
               seq = v.waitCommand(after, timeout_s, &c);
             }
             return py::make_tuple(seq, c.t_s, c.thrust_N, c.rpm);
           },
           py::arg("after_seq"), py::arg("timeout_s"))
      .def("monotonic_from_flight_time", &ExternalVehicle::monotonicFromFlightTime, py::arg("t_s"))
      .def_property_readonly("stats", &ExternalVehicle::stats)
      .def("reset", &ExternalVehicle::reset, py::arg("seed") = 0)
      .def("send_rotor_command",
           [](ExternalVehicle& v, double t, const Vec4& thrust) {
             RotorCommand c;
             c.t_s = t;
             c.thrust_N = thrust;
             return v.sendRotorCommand(c);
           },
           py::arg("t_s"), py::arg("thrust_N"))
      .def(
          "step",
          [](ExternalVehicle& v, double t) {
            VehicleFeedback fb;
            Status st;
            {
              py::gil_scoped_release nogil;
              st = v.step(t, &fb);
            }
            py::dict d;
            d["status"] = st;
            const SensorOutputs& s = fb.sensors;
            d["imu"] = s.has_imu ? py::object(py::make_tuple(s.imu.t_s, s.imu.specific_force_B, s.imu.gyro_B)) : py::none();
            d["rotor_speed"] = s.has_rotor_speed ? py::object(py::make_tuple(s.rotor_speed.t_s, s.rotor_speed.rpm)) : py::none();
            d["odometry"] = s.has_odometry ? py::object(py::make_tuple(s.odometry.t_s, s.odometry.p_W, s.odometry.q_WB,
                                                                      s.odometry.v_W, s.odometry.w_B))
                                           : py::none();
            if (fb.has_scan) {
              const LidarScan& sc = v.lastScan();
              d["scan"] = py::make_tuple(sc.t_s, Eigen::Matrix3Xd(sc.points_B.leftCols(sc.count)));
              d["scan_point_t_s"] = Eigen::VectorXd(sc.point_t_s.head(sc.count));
              d["scan_origin_B"] = sc.origin_B;
            } else {
              d["scan"] = py::none();
            }
            d["has_truth"] = fb.has_truth;
            return d;
          },
          py::arg("t_s"), "One vehicle-loop step (tests; the FlightSystem calls it from C++)");

  py::class_<SimulatedVehicle, VehicleInterface, std::shared_ptr<SimulatedVehicle>>(
      m, "SimulatedVehicle", "The built-in simulator as a vehicle (rigid body, aerodynamics, sensors, LiDAR, collisions)")
      .def(py::init([](std::shared_ptr<World> w, const VehicleParams& v, const SimulatedVehicleParams& p,
                       const VehicleState& initial) { return std::make_shared<SimulatedVehicle>(w, v, p, initial); }),
           py::arg("world"), py::arg("vehicle"), py::arg("params"), py::arg("initial"))
      .def("reset", &SimulatedVehicle::reset, py::arg("seed") = 0)
      .def("add_effect", &SimulatedVehicle::addEffect, py::arg("effect"))
      .def("set_rotor_command",
           [](SimulatedVehicle& v, const Vec4& thrust) {
             RotorCommand c;
             c.t_s = v.simulator().time();
             c.thrust_N = thrust;
             return v.sendRotorCommand(c);
           },
           py::arg("thrust_N"))
      .def_property_readonly("time", [](const SimulatedVehicle& v) { return v.simulator().time(); })
      .def_property_readonly("dt", [](const SimulatedVehicle& v) { return v.simulator().dt(); })
      .def_property_readonly("state", [](const SimulatedVehicle& v) { return v.simulator().state(); })
      .def_property_readonly("rotor_command", [](const SimulatedVehicle& v) { return v.simulator().rotorCommand(); })
      .def(
          "run_until",
          [](SimulatedVehicle& v, double t_end_s, int max_steps) {
            Batch b;
            {
              py::gil_scoped_release nogil;
              b = runBatch(v, t_end_s, max_steps);
            }
            py::dict d;
            d["steps"] = b.steps;
            d["status"] = b.status;
            d["imu"] = rows(b.imu, 7);
            d["rotor_speed"] = rows(b.rpm, 5);
            d["odometry"] = rows(b.odom, 14);
            py::list scans;
            for (auto& s : b.scans) scans.append(py::make_tuple(s.first, s.second));
            d["scans"] = scans;
            d["collided"] = b.last.collided;
            d["clearance_m"] = b.last.clearance_m;
            d["contact_point_W"] = b.last.contact.point_W;
            return d;
          },
          py::arg("t_end_s"), py::arg("max_steps") = 1000,
          "Physics ticks until t_end_s (at most max_steps), GIL released; returns the sensor samples "
          "(rows: imu t,f_B,w_B; rotor_speed t,rpm; odometry t,p,q,v,w), scans and collision state");

  // ---- protocol helpers ----------------------------------------------------------------------
  m.def("enu_to_ned", &enuToNed, py::arg("v"), "World vector ENU → NED (its own inverse)");
  m.def("flu_to_frd", &fluToFrd, py::arg("v"), "Body vector FLU → FRD (its own inverse)");
  m.def("quat_flu_enu_to_frd_ned", &quatFluEnuToFrdNed, py::arg("q_wxyz"),
        "Attitude body(FLU)→world(ENU) → body(FRD)→world(NED), [w,x,y,z], w ≥ 0 (its own inverse)");
  m.def(
      "pack_scan",
      [](const py::object& key, std::uint32_t seq, double t_boot_s, const Eigen::Ref<const Eigen::Matrix3Xd>& pts) {
        std::vector<std::uint8_t> out;
        if (!packScan(toKey(key), seq, t_boot_s, pts, &out))
          throw ConfigError("points_B", "scan too large for one datagram");
        return py::bytes(reinterpret_cast<const char*>(out.data()), out.size());
      },
      py::arg("key"), py::arg("seq"), py::arg("t_boot_s"), py::arg("points_B"),
      "A LiDAR scan datagram (link_protocol.hpp), points_B 3×N");

  py::class_<TimeSync>(m, "TimeSync", "Vehicle boot clock ↔ host monotonic clock from TIMESYNC exchanges")
      .def(py::init<int>(), py::arg("window") = 20)
      .def("add", &TimeSync::add, py::arg("tc1_ns"), py::arg("ts1_ns"), py::arg("now_ns"))
      .def_property_readonly("offset_ns",
                             [](const TimeSync& t) { return t.synced() ? py::object(py::int_(t.offsetNs())) : py::none(); })
      .def_property_readonly("rtt_ns",
                             [](const TimeSync& t) { return t.synced() ? py::object(py::int_(t.rttNs())) : py::none(); })
      .def("to_host_s", &TimeSync::toHostSeconds, py::arg("vehicle_ns"), py::arg("arrival_ns"));

  // ---- companion side ------------------------------------------------------------------------
  py::enum_<LinkCommandMode>(m, "LinkCommandMode")
      .value("rotor", LinkCommandMode::kRotor)
      .value("attitude", LinkCommandMode::kAttitude);
  py::enum_<LidarInput>(m, "LidarInput")
      .value("datagram", LidarInput::kDatagram)
      .value("livox_sdk2", LidarInput::kLivoxSdk2);
  bindParams<LivoxSdk2Params>(m, "LivoxSdk2Params", "Livox SDK2 input: the Mid-360's mount and frame assembly");
  bindParams<CompanionLinkParams>(m, "CompanionLinkParams");

  py::class_<CompanionLink>(m, "CompanionLink",
                            "Companion side of the MAVLink link: its own receive/transmit threads feed an ExternalVehicle")
      .def(py::init([](const CompanionLinkParams& p, const VehicleParams& v, const py::object& key,
                       std::shared_ptr<ExternalVehicle> ev) {
             return std::make_unique<CompanionLink>(p, v, toKey(key), std::move(ev));
           }),
           py::arg("params"), py::arg("vehicle"), py::arg("key"), py::arg("external"))
      .def("start", &CompanionLink::start)
      .def("stop", &CompanionLink::stop, py::call_guard<py::gil_scoped_release>())
      .def("wait_heartbeat", &CompanionLink::waitHeartbeat, py::arg("timeout_s"),
           py::call_guard<py::gil_scoped_release>())
      .def("send_command_now", &CompanionLink::sendCommandNow, py::arg("thrust_N"),
           py::call_guard<py::gil_scoped_release>())
      .def("send_rate_target_now", &CompanionLink::sendRateTargetNow, py::arg("w_B"), py::arg("thrust_fraction"),
           py::call_guard<py::gil_scoped_release>())
      .def("send_odometry", &CompanionLink::sendOdometry, py::arg("t_mono_s"), py::arg("p_W"), py::arg("q_WB"),
           py::arg("v_W"), py::arg("w_B"))
      .def("take_round_trips",
           [](CompanionLink& l) {
             const std::vector<double> v = l.takeRoundTrips();
             py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
             std::copy(v.begin(), v.end(), a.mutable_data());
             return a;
           },
           "Command round trips [s] since the previous call")
      .def("take_events", [](CompanionLink& l) { return eventList(l.takeEvents()); },
           "[(host monotonic s, text)] since the previous call")
      .def_property_readonly("stats", [](const CompanionLink& l) {
        const CompanionLinkStats s = l.stats();
        py::dict d = countersDict(s.mavlink);
        d["telemetry_rx"] = s.telemetry_rx;
        d["imu_rx"] = s.imu_rx;
        d["rotor_speed_rx"] = s.rotor_speed_rx;
        d["odometry_rx"] = s.odometry_rx;
        d["heartbeats_rx"] = s.heartbeats_rx;
        d["commands_sent"] = s.commands_sent;
        d["acks"] = s.acks;
        d["scans_rx"] = s.scans_rx;
        d["scans_rejected"] = s.scans_rejected;
        d["lidar_foreign"] = s.lidar_foreign;
        const LivoxSdk2Stats& x = s.livox;
        py::dict lv;
        lv["packets"] = x.packets;
        lv["accepted"] = x.accepted;
        lv["truncated"] = x.truncated;
        lv["bad_length"] = x.bad_length;
        lv["bad_header"] = x.bad_header;
        lv["bad_crc"] = x.bad_crc;
        lv["imu"] = x.imu;
        lv["unsupported"] = x.unsupported;
        lv["out_of_order"] = x.out_of_order;
        lv["lost_packets"] = x.lost_packets;
        lv["no_return"] = x.no_return;
        lv["points"] = x.points;
        lv["points_dropped"] = x.points_dropped;
        lv["frames"] = x.frames;
        lv["frames_dropped"] = x.frames_dropped;
        lv["clock_resets"] = x.clock_resets;
        lv["clock_offset_s"] = std::isfinite(x.clock_offset_s) ? py::object(py::float_(x.clock_offset_s)) : py::none();
        d["livox"] = lv;
        d["max_gap_s"] = s.max_gap_s;
        d["last_telemetry_mono_s"] = s.last_telemetry_mono_s;
        d["link_lost"] = s.link_lost;
        d["commands_withheld"] = s.commands_withheld;
        d["timesync_rtt_s"] = s.timesync_valid ? py::object(py::float_(s.timesync_rtt_s)) : py::none();
        d["timesync_offset_s"] = s.timesync_valid ? py::object(py::float_(s.timesync_offset_s)) : py::none();
        d["local_port"] = s.local_port;
        d["lidar_port"] = s.lidar_port;
        d["realtime"] = s.realtime;
        d["vehicle_session"] = s.vehicle_session;
        d["companion_session"] = s.companion_session;
        return d;
      });

  // ---- vehicle side --------------------------------------------------------------------------
  py::enum_<VehicleFailsafe>(m, "VehicleFailsafe").value("land", VehicleFailsafe::kLand).value("cut", VehicleFailsafe::kCut);
  py::enum_<SimFirmware>(m, "SimFirmware").value("lua", SimFirmware::kLuaScript).value("stock", SimFirmware::kStock);
  py::enum_<SimLidarFormat>(m, "SimLidarFormat")
      .value("datagram", SimLidarFormat::kDatagram)
      .value("livox_sdk2", SimLidarFormat::kLivoxSdk2);
  bindParams<RatePidParams>(m, "RatePidParams", "One axis of the stock rate loop (ArduPilot ATC_RAT_* units)");
  bindParams<MavlinkSimVehicleParams>(m, "MavlinkSimVehicleParams");
  m.def("ardupilot_param_type", [](const std::string& name) { return static_cast<int>(arduPilotParamType(name)); },
        py::arg("name"), "MAV_PARAM_TYPE of the parameter as ArduPilot Copter declares it (REAL32 if not listed)");

  py::class_<MavlinkSimVehicle>(m, "MavlinkSimVehicle",
                                "A SimulatedVehicle served as a MAVLink vehicle (physics and receive threads in C++)")
      .def(py::init([](const MavlinkSimVehicleParams& p, const VehicleParams& v, const py::object& key,
                       std::shared_ptr<SimulatedVehicle> sim, std::uint64_t seed) {
             return std::make_unique<MavlinkSimVehicle>(p, v, toKey(key), std::move(sim), seed);
           }),
           py::arg("params"), py::arg("vehicle"), py::arg("key"), py::arg("sim"), py::arg("seed") = 0)
      .def("start", &MavlinkSimVehicle::start, py::arg("duration_s"))
      .def("stop", &MavlinkSimVehicle::stop, py::call_guard<py::gil_scoped_release>())
      .def("wait", &MavlinkSimVehicle::wait, py::arg("timeout_s"), py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("local_port", &MavlinkSimVehicle::localPort)
      .def_property_readonly("session", &MavlinkSimVehicle::session, "this boot's session (DPC_BOOT)")
      .def("boot_s", &MavlinkSimVehicle::bootSeconds)
      .def_property_readonly("mode", [](const MavlinkSimVehicle& v) { return std::string(toString(v.mode())); })
      .def_property_readonly("command_thrust", &MavlinkSimVehicle::commandThrust)
      .def_property_readonly("attitude_target", &MavlinkSimVehicle::attitudeTarget)
      .def_property_readonly("state", &MavlinkSimVehicle::state)
      .def_property_readonly("events", [](const MavlinkSimVehicle& v) { return eventList(v.events()); })
      .def("set_transmit_enabled", &MavlinkSimVehicle::setTransmitEnabled, py::arg("on"))
      .def("set_parameters", &MavlinkSimVehicle::setParameters, py::arg("values"),
           "the parameter table served over PARAM_*: [(NAME, value), ...] in index order")
      .def_property_readonly("parameters", [](const MavlinkSimVehicle& v) {
        py::list out;  // (name, value, MAV_PARAM_TYPE) in index order
        for (const SimParam& q : v.parameters())
          out.append(py::make_tuple(q.name, q.value, static_cast<int>(q.type)));
        return out;
      })
      .def_property_readonly("record", [](const MavlinkSimVehicle& v) {
        const MavlinkSimVehicleRecord r = v.record();
        py::dict d = countersDict(r.mavlink);
        d["duration_s"] = r.duration_s;
        d["physics_steps"] = r.physics_steps;
        d["sim_time_s"] = r.sim_time_s;
        d["max_lag_s"] = r.max_lag_s;
        d["overruns"] = r.overruns;
        d["fc_stalls"] = r.fc_stalls;
        d["fc_held_ticks"] = r.fc_held_ticks;
        d["max_step_s"] = r.max_step_s;
        d["max_wake_late_s"] = r.max_wake_late_s;
        d["collided"] = r.collided;
        d["touched_down"] = r.touched_down;
        d["touchdown_speed_m_s"] = std::isfinite(r.touchdown_speed_m_s) ? py::object(py::float_(r.touchdown_speed_m_s)) : py::none();
        d["contact_point_W"] = r.contact_point_W;
        d["min_clearance_m"] = std::isfinite(r.min_clearance_m) ? py::object(py::float_(r.min_clearance_m)) : py::none();
        d["mode"] = std::string(toString(r.mode));
        d["commands_accepted"] = r.commands_accepted;
        d["commands_rejected"] = r.commands_rejected;
        d["commands_ignored"] = r.commands_ignored;
        d["rejected_session"] = r.rejected_session;
        d["session"] = r.session;
        d["companion_session"] = r.companion_session;
        d["firmware"] = r.firmware == SimFirmware::kStock ? "stock" : "lua";
        d["odometry_in"] = r.odometry_in;
        d["scans_sent"] = r.scans_sent;
        d["lidar_packets_sent"] = r.lidar_packets_sent;
        d["realtime"] = r.realtime;
        d["signing"] = r.signing;
        d["setup_signing"] = r.setup_signing;
        d["param_sets"] = r.param_sets;
        return d;
      });
}
