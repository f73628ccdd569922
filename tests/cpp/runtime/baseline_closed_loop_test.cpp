// The ablation's baseline controllers in closed loop with the simulator (true state fed back,
// sensors off): the PID cascade (position/velocity/attitude at 100 Hz, rate PID at 500 Hz) and
// the SE3 law (100 Hz, its pass-through rate law) with and without the position integrator.
// They hold hover against a steady side force and track a short rest-to-rest trajectory; a
// wrong sign in any feedback term makes one of these fail.
#include <gtest/gtest.h>

#include <memory>

#include "dapcf/control/geometric_controller.hpp"
#include "dapcf/control/pid_cascade.hpp"
#include "dapcf/control/position_integrator.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/sim/external_effect.hpp"
#include "dapcf/sim/simulator.hpp"

namespace dapcf {
namespace {

enum class Kind { kPid, kSe3, kSe3Integral };

struct Result {
  double final_error_m = 0.0;  // at the end
  double max_error_m = 0.0;    // over the run
  bool finite = true;
};

Result fly(Kind kind, const PolynomialTrajectory& traj, double duration_s, const Vec3& force_W) {
  VehicleParams v;
  SimulatorParams sp;
  sp.sensors_enabled = false;
  Simulator sim(v, sp);
  const FlatOutput f0 = traj.sample(traj.startTime());
  sim.reset(VehicleState::hover(f0.p, v.hoverThrustPerRotorN()), 1);
  sim.addEffect(std::make_shared<ConstantWrenchEffect>(force_W, Vec3::Zero()));
  PidCascade pid(v, PidCascadeParams{});
  PidRateLoop rate(v, PidCascadeParams{});
  GeometricController se3(v, GeometricControllerParams{});
  PositionIntegrator integ(PositionIntegratorParams{});
  RateCommand cmd;
  Status last = Status::kOk;
  Vec3 w_prev = Vec3::Zero(), w_dot_f = Vec3::Zero();
  Result r;
  const int steps = static_cast<int>(duration_s * 1000.0);
  for (int k = 0; k < steps; ++k) {
    const double t = sim.time();
    const VehicleState& s = sim.state();
    const FlatOutput ref = traj.sample(std::min(t, traj.endTime()));
    if (k % 10 == 0) {
      if (kind == Kind::kPid) {
        last = pid.step(t, s, ref, &cmd);
      } else {
        Vec3 a_I = Vec3::Zero();
        if (kind == Kind::kSe3Integral) integ.step(t, ref.p - s.p_W, last == Status::kSaturated, &a_I);
        last = se3.step(t, s, ref, -v.mass_kg * a_I, &cmd);
      }
      if (kind != Kind::kPid) sim.setRotorCommand(cmd.thrust_ff_N);
    }
    // Angular acceleration for the rate D term: finite difference low-passed at 50 Hz
    // (PX4's IMU_DGYRO_CUTOFF of the 250 Racer).
    w_dot_f += 0.239 * ((s.w_B - w_prev) / 0.001 - w_dot_f);
    w_prev = s.w_B;
    if (kind == Kind::kPid && k % 2 == 0) {
      FilteredSignals f;
      f.t_s = t;
      f.w_f_B = s.w_B;
      f.w_dot_f_B = w_dot_f;
      f.thrust_f_N = s.thrust_N;
      f.tau_f_B.setZero();
      RotorCommand out;
      rate.step(t, cmd, f, &out);
      sim.setRotorCommand(out.thrust_N);
    }
    sim.step();
    const double e = (sim.state().p_W - traj.sample(std::min(sim.time(), traj.endTime())).p).norm();
    if (!std::isfinite(e)) {
      r.finite = false;
      return r;
    }
    r.max_error_m = std::max(r.max_error_m, e);
    r.final_error_m = e;
  }
  return r;
}

PolynomialTrajectory hoverAt(const Vec3& p, double duration_s) { return restToRest(p, p, duration_s, 0.0, 0.0); }

TEST(BaselineClosedLoop, PidCascadeHoldsHoverAgainstASideForceAndTracks) {
  const Result hold = fly(Kind::kPid, hoverAt(Vec3(0, 0, 1), 1.0), 16.0, Vec3(0.4, -0.3, 0.0));
  ASSERT_TRUE(hold.finite);
  // PX4's default velocity I (0.4 /s²) removes the offset slowly: 0.16 m at 2 s, < 1 cm at 16 s.
  EXPECT_LT(hold.final_error_m, 0.015);
  EXPECT_LT(hold.max_error_m, 0.25);
  const Result track = fly(Kind::kPid, restToRest(Vec3(0, 0, 1), Vec3(1.5, 0.5, 1.3), 3.0, 0.0, 0.0), 12.0, Vec3::Zero());
  ASSERT_TRUE(track.finite);
  EXPECT_LT(track.max_error_m, 0.20);
  EXPECT_LT(track.final_error_m, 0.02);
}

TEST(BaselineClosedLoop, Se3TracksAndItsIntegralRemovesTheSteadyOffset) {
  const Vec3 force(0.4, -0.3, 0.0);
  const Result plain = fly(Kind::kSe3, hoverAt(Vec3(0, 0, 1), 1.0), 16.0, force);
  const Result integral = fly(Kind::kSe3Integral, hoverAt(Vec3(0, 0, 1), 1.0), 16.0, force);
  ASSERT_TRUE(plain.finite && integral.finite);
  // Without integral action the offset is ‖F‖ / (m K_p) = 0.5 / (1.05 · 6) ≈ 0.08 m.
  EXPECT_NEAR(plain.final_error_m, 0.5 / (1.05 * 6.0), 0.005);
  EXPECT_LT(integral.final_error_m, 0.015);
  for (Kind k : {Kind::kSe3, Kind::kSe3Integral}) {
    const Result track = fly(k, restToRest(Vec3(0, 0, 1), Vec3(1.5, 0.5, 1.3), 3.0, 0.0, 0.0), 12.0, Vec3::Zero());
    ASSERT_TRUE(track.finite);
    EXPECT_LT(track.max_error_m, 0.10);
    EXPECT_LT(track.final_error_m, 0.02);
  }
}

}  // namespace
}  // namespace dapcf
