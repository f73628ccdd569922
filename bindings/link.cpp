// dapcf._core: the vehicle link (issue 9). ExternalVehicle is the runtime side of a MAVLink
// vehicle (python/dapcf/link.py feeds it); SimulatedVehicle is exposed for the simulated MAVLink
// vehicle (python/dapcf/vehicle.py), which steps it in batches with the GIL released.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>

#include <vector>

#include "dapcf/runtime/external_vehicle.hpp"
#include "dapcf/runtime/simulated_vehicle.hpp"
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

}  // namespace

DAPCF_BINDING(85, link) {
  py::class_<ExternalVehicleParams>(m, "ExternalVehicleParams")
      .def(py::init<>())
      .def_readwrite("imu_queue_capacity", &ExternalVehicleParams::imu_queue_capacity)
      .def_readwrite("rotor_speed_queue_capacity", &ExternalVehicleParams::rotor_speed_queue_capacity)
      .def_readwrite("odometry_queue_capacity", &ExternalVehicleParams::odometry_queue_capacity)
      .def_readwrite("max_scan_points", &ExternalVehicleParams::max_scan_points)
      .def_readwrite("max_future_stamp_s", &ExternalVehicleParams::max_future_stamp_s)
      .def("validate", &ExternalVehicleParams::validate);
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
}
