#pragma once
// The MDNMPC benchmark and closed-loop test problems, shared by
// tests/cpp/runtime/mdnmpc_closed_loop_test.cpp, bench/mpc_bench.cpp and the bench bindings:
// a 1 m step, hover recovery from a 30° tilt with body rates, and a 1 m/s circle, flown in
// closed loop with the simulator (true state fed back, MPC at 100 Hz, u_0 held between
// samples on a thrust-lag plant).
#include <chrono>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "dapcf/control/mdnmpc.hpp"
#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/model/flatness.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/sim/simulator.hpp"

namespace dapcf::mpc_scenarios {

// Quintic matching position, velocity and acceleration at both ends of [0, T].
inline TrajectoryPiece hermitePiece(const Vec3& p0, const Vec3& v0, const Vec3& a0, const Vec3& p1, const Vec3& v1,
                                    const Vec3& a1, double T) {
  TrajectoryPiece piece;
  piece.duration_s = T;
  Eigen::Matrix3d M;
  M << T * T * T, T * T * T * T, T * T * T * T * T, 3 * T * T, 4 * T * T * T, 5 * T * T * T * T, 6 * T, 12 * T * T,
      20 * T * T * T;
  const Eigen::PartialPivLU<Eigen::Matrix3d> lu(M);
  for (int d = 0; d < 3; ++d) {
    const double c0 = p0(d), c1 = v0(d), c2 = 0.5 * a0(d);
    const Eigen::Vector3d rhs(p1(d) - c0 - c1 * T - c2 * T * T, v1(d) - c1 - 2 * c2 * T, a1(d) - 2 * c2);
    const Eigen::Vector3d c = lu.solve(rhs);
    piece.coeffs.row(d) << c0, c1, c2, c(0), c(1), c(2);
  }
  return piece;
}

// Hold p from t0 for duration_s (a reference step when the vehicle starts elsewhere).
inline PolynomialTrajectory hold(const Vec3& p, double duration_s, double t0 = 0.0) {
  TrajectoryPiece piece;
  piece.duration_s = duration_s;
  piece.coeffs.col(0) = p;
  return PolynomialTrajectory({piece}, t0, 0.0);
}

// Circle of radius r at height z about (cx, cy), speed v, `laps` laps, approximated by quintic
// Hermite pieces (pieces_per_lap of them; 64 per lap keeps the fit error below 1e-6 m).
inline PolynomialTrajectory circle(double r, double v, double z, double laps, const Vec2& centre = Vec2::Zero(),
                                   int pieces_per_lap = 64) {
  const double w = v / r;
  const double period = 2.0 * M_PI / w;
  const int n = static_cast<int>(std::ceil(laps * pieces_per_lap));
  const double T = laps * period / n;
  auto pos = [&](double t) { return Vec3(centre.x() + r * std::cos(w * t), centre.y() + r * std::sin(w * t), z); };
  auto vel = [&](double t) { return Vec3(-r * w * std::sin(w * t), r * w * std::cos(w * t), 0.0); };
  auto acc = [&](double t) { return Vec3(-r * w * w * std::cos(w * t), -r * w * w * std::sin(w * t), 0.0); };
  std::vector<TrajectoryPiece> pieces;
  for (int i = 0; i < n; ++i) {
    const double a = i * T, b = (i + 1) * T;
    pieces.push_back(hermitePiece(pos(a), vel(a), acc(a), pos(b), vel(b), acc(b), T));
  }
  return PolynomialTrajectory(pieces, 0.0, 0.0);
}

// The state the reference prescribes at time t (flatness), for starting on the trajectory.
inline VehicleState stateOnTrajectory(const VehicleParams& vehicle, const PolynomialTrajectory& traj, double t,
                                      const Vec3& f_ext_W = Vec3::Zero()) {
  DifferentialFlatness flat(vehicle);
  ReferenceState ref;
  flat.compute(traj.sample(t), &ref, f_ext_W);
  VehicleState s;
  s.p_W = ref.p_W;
  s.q_WB = ref.q_WB;
  s.v_W = ref.v_W;
  s.w_B = ref.w_B;
  s.thrust_N = ref.thrust_N;
  return s;
}

struct Scenario {
  std::string name;
  PolynomialTrajectory trajectory;
  VehicleState initial;
  double duration_s = 0.0;
};

// "step": 1 m step in x and 0.5 m in z from hover; "recovery": hover recovery from a 30° tilt
// about a horizontal axis with body rates (1, −1, 0.5) rad/s; "circle": 1 m/s circle, r = 2 m.
inline Scenario make(const std::string& name, const VehicleParams& vehicle) {
  Scenario s;
  s.name = name;
  const double hover = vehicle.hoverThrustPerRotorN();
  if (name == "step") {
    s.trajectory = hold(Vec3(1.0, 0.0, 1.5), 10.0);
    s.initial = VehicleState::hover(Vec3(0.0, 0.0, 1.0), hover);
    s.duration_s = 4.0;
  } else if (name == "recovery") {
    s.trajectory = hold(Vec3(0.0, 0.0, 1.0), 10.0);
    s.initial = VehicleState::hover(Vec3(0.0, 0.0, 1.0), hover);
    s.initial.q_WB = quatToWxyz(Quat(Eigen::AngleAxisd(M_PI / 6.0, Vec3(1.0, 1.0, 0.0).normalized())));
    s.initial.w_B = Vec3(1.0, -1.0, 0.5);
    s.duration_s = 3.0;
  } else if (name == "circle") {
    s.trajectory = circle(2.0, 1.0, 1.0, 1.5);
    s.initial = stateOnTrajectory(vehicle, s.trajectory, 0.0);
    s.duration_s = 1.5 * 2.0 * M_PI * 2.0 / 1.0;
  } else {
    throw ConfigError("scenario", "unknown scenario '" + name + "' (choose step, recovery or circle)");
  }
  return s;
}

inline std::vector<std::string> names() { return {"step", "recovery", "circle"}; }

struct ClosedLoopResult {
  std::vector<double> t_s;
  std::vector<Vec3> p_W;          // true position at each MPC sample
  std::vector<Vec3> p_ref_W;      // reference position at each sample
  std::vector<Vec4> u_N;          // command sent
  std::vector<double> solve_ms;   // solver wall time per sample
  double closed_loop_cost = 0.0;  // Σ stage cost of the flown (x, u) against the reference, × dt_control
  int fails = 0;                  // samples whose status was not kOk
  double rmse_m = 0.0;
  double max_error_m = 0.0;
  bool bounds_ok = true;          // every command finite and inside the rotor box
};

// Flies the scenario: MPC at rate_hz on the true state, u_0 held between samples.
// f_hat_W is the force estimate handed to the MPC (the test feeds the true value).
inline ClosedLoopResult run(Mdnmpc& mpc, Simulator& sim, const Scenario& sc, double rate_hz = 100.0,
                            const Vec3& f_hat_W = Vec3::Zero()) {
  ClosedLoopResult r;
  const VehicleParams& v = sim.model().params();
  const int substeps = std::max(1, static_cast<int>(std::lround(1.0 / (rate_hz * sim.dt()))));
  const double Tc = substeps * sim.dt();
  const int samples = static_cast<int>(std::floor(sc.duration_s / Tc + 1e-9));
  mpc.reset();
  sim.reset(sc.initial, 0);
  MdnmpcInput in;
  in.trajectory = &sc.trajectory;
  in.disturbance.f_ext_W = f_hat_W;
  in.disturbance.tau_ext_B.setZero();
  MdnmpcOutput out;
  double se = 0.0;
  for (int i = 0; i < samples; ++i) {
    const double t = sim.time();
    in.state = sim.state();
    const Status s = mpc.step(t, in, &out);
    if (s != Status::kOk) ++r.fails;
    if (!out.thrust_N.allFinite() || out.thrust_N.minCoeff() < v.rotor_thrust_min_N ||
        out.thrust_N.maxCoeff() > v.rotor_thrust_max_N)
      r.bounds_ok = false;
    const ReferenceState& ref = mpc.reference().states[0];
    const StateVector x = in.state.toVector();
    r.closed_loop_cost +=
        Tc * (mpc.problem().stateCost(x, ref) + mpc.problem().inputCost(out.thrust_N, mpc.reference().inputs[0]));
    const Vec3 e = in.state.p_W - ref.p_W;
    se += e.squaredNorm();
    r.max_error_m = std::max(r.max_error_m, e.norm());
    r.t_s.push_back(t);
    r.p_W.push_back(in.state.p_W);
    r.p_ref_W.push_back(ref.p_W);
    r.u_N.push_back(out.thrust_N);
    r.solve_ms.push_back(out.solve_time_ms);
    sim.setRotorCommand(out.thrust_N);
    for (int j = 0; j < substeps; ++j) sim.step();
  }
  r.rmse_m = samples > 0 ? std::sqrt(se / samples) : 0.0;
  return r;
}

}  // namespace dapcf::mpc_scenarios
