#pragma once
// Message types shared between sim, estimation, control, planning and runtime (DESIGN §3:
// those layers share only these). Every field starts as NaN; receivers reject non-finite input.
#include "dapcf/core/quaternion.hpp"
#include "dapcf/core/types.hpp"

namespace dapcf {

// Full vehicle state in the paper's order. Also the simulator's ground truth.
struct VehicleState {
  Vec3 p_W = nanVec3();
  Vec4 q_WB = nanVec4();   // [w, x, y, z], body → world
  Vec3 v_W = nanVec3();
  Vec3 w_B = nanVec3();
  Vec4 thrust_N = nanVec4();  // actual rotor thrusts t

  StateVector toVector() const {
    StateVector x;
    x << p_W, q_WB, v_W, w_B, thrust_N;
    return x;
  }
  static VehicleState fromVector(const StateVector& x) {
    VehicleState s;
    s.p_W = x.segment<3>(sx::kP);
    s.q_WB = x.segment<4>(sx::kQ);
    s.v_W = x.segment<3>(sx::kV);
    s.w_B = x.segment<3>(sx::kW);
    s.thrust_N = x.segment<4>(sx::kT);
    return s;
  }
  // Level hover at p with every rotor at thrust_per_rotor_N.
  static VehicleState hover(const Vec3& p, double thrust_per_rotor_N) {
    VehicleState s;
    s.p_W = p;
    s.q_WB = Vec4(1, 0, 0, 0);
    s.v_W.setZero();
    s.w_B.setZero();
    s.thrust_N.setConstant(thrust_per_rotor_N);
    return s;
  }
  bool finite() const { return p_W.allFinite() && q_WB.allFinite() && v_W.allFinite() && w_B.allFinite() && thrust_N.allFinite(); }
};

// External wrench acting on the rigid body, paper eqs. (1) and (3).
struct ExternalWrench {
  Vec3 f_ext_W = Vec3::Zero();
  Vec3 tau_ext_B = Vec3::Zero();
};

// IMU: specific force (what an accelerometer measures, a - g in the body frame) and gyro.
struct ImuSample {
  double t_s = kNaN;
  Vec3 specific_force_B = nanVec3();
  Vec3 gyro_B = nanVec3();
};

// Rotor speed telemetry in rpm (ESC telemetry).
struct RotorSpeedSample {
  double t_s = kNaN;
  Vec4 rpm = nanVec4();
};

// Odometry (motion capture / LiDAR-inertial odometry): stamped at the measurement time,
// delivered after its latency.
struct OdometrySample {
  double t_s = kNaN;
  Vec3 p_W = nanVec3();
  Vec4 q_WB = nanVec4();
  Vec3 v_W = nanVec3();
  Vec3 w_B = nanVec3();
  // What the source knows of its own error (LiDAR-inertial odometry reports it; motion capture
  // and truth-plus-noise sources leave it NaN and the estimator uses its configured noise).
  // Position information (inverse covariance, world frame, 1/m²): a zero eigenvalue marks a
  // direction the frame's geometry did not constrain (a straight tunnel's axis), along which the
  // source's position is dead-reckoned and must not be trusted.
  Mat3 position_information_W = Mat3::Constant(kNaN);
  double attitude_std_rad = kNaN;  // 1σ of each attitude error angle
  int degenerate_directions = 0;   // how many eigen-directions fell below the source's threshold
};

// Observers' output (paper eqs. (outer), (inner), (disturbance intensity)).
struct DisturbanceEstimate {
  double t_s = kNaN;
  Vec3 f_ext_W = nanVec3();
  Vec3 tau_ext_B = nanVec3();
  double intensity = kNaN;       // d(t) = w_f ||f|| + w_tau ||tau||
  double peak_intensity = kNaN;  // sliding-window peak d_p(t)
};

// Filtered signals the inner INDI loop needs, produced by the estimation layer.
struct FilteredSignals {
  double t_s = kNaN;
  Vec3 w_f_B = nanVec3();       // filtered body rate
  Vec3 w_dot_f_B = nanVec3();   // filtered angular acceleration
  Vec4 thrust_f_N = nanVec4();  // rotor thrusts from filtered rotor speeds
  Vec3 tau_f_B = nanVec3();     // M_t torque of thrust_f_N (same filter as w_dot_f_B)
};

// MDNMPC output handed to the inner INDI loop: collective thrust, desired rate and its
// derivative, and the NMPC's own rotor thrusts (sent straight when INDI is off).
struct RateCommand {
  double t_s = kNaN;
  double collective_thrust_N = kNaN;
  Vec3 w_des_B = nanVec3();
  Vec3 w_dot_des_B = nanVec3();
  Vec4 thrust_ff_N = nanVec4();
};

// Rotor-level command to the vehicle.
struct RotorCommand {
  double t_s = kNaN;
  Vec4 thrust_N = nanVec4();
  Vec4 rpm = nanVec4();
};

// Flat output of the trajectory (position derivatives up to snap, yaw up to its 2nd derivative).
struct FlatOutput {
  double t_s = kNaN;
  Vec3 p = nanVec3();
  Vec3 v = nanVec3();
  Vec3 a = nanVec3();
  Vec3 j = nanVec3();
  Vec3 s = nanVec3();
  double yaw = kNaN;
  double yaw_rate = kNaN;
  double yaw_acc = kNaN;
};

// Full reference state from differential flatness.
struct ReferenceState {
  double t_s = kNaN;
  Vec3 p_W = nanVec3();
  Vec4 q_WB = nanVec4();
  Vec3 v_W = nanVec3();
  Vec3 w_B = nanVec3();
  Vec3 w_dot_B = nanVec3();
  double collective_thrust_N = kNaN;
  Vec4 thrust_N = nanVec4();
  // Horizontal unit vector across the path at this point (the MDNMPC's cross-track weight,
  // control/mdnmpc_problem.hpp); zero where no direction of travel is known.
  Vec3 cross_track_W = Vec3::Zero();

  StateVector toStateVector() const {
    StateVector x;
    x << p_W, q_WB, v_W, w_B, thrust_N;
    return x;
  }
};

// One scan: the first `count` columns of points_B are valid returns (body frame, m).
// A sweeping sensor takes each point at its own time from the pose the body had then, so the
// points of a moving vehicle are distorted; point_t_s lets the receiver deskew them (each point
// transformed by the estimated pose at its own time). An instantaneous scan has every point_t_s
// equal to t_s.
struct LidarScan {
  double t_s = kNaN;          // frame end: the time the last point was taken
  int count = 0;
  Vec3 origin_B = nanVec3();  // sensor origin in the body frame (its mount)
  Eigen::Matrix3Xd points_B;  // each in the body frame of its own time
  Eigen::VectorXd ranges_m;
  Eigen::VectorXd point_t_s;  // per-point time, s (same clock as t_s)
};

struct CollisionReport {
  bool collided = false;
  double t_s = kNaN;
  Vec3 point_W = nanVec3();      // deepest body point
  Vec3 normal_W = nanVec3();     // surface normal there, into free space
  double penetration_m = kNaN;   // depth of the deepest body point (> 0 in contact)
  double speed_m_s = kNaN;       // the body's speed at the contact, where the reporter knows it
};

// What the world did to the vehicle during the last step: the ground truth observers are
// scored against. force_W and torque_B are the total external wrench (ΔT_i included,
// nominal rotor drag excluded, parasitic drag included), matching f_ext and τ_ext of paper
// eqs. (1), (3).
struct TrueDisturbance {
  double t_s = kNaN;
  Vec3 force_W = nanVec3();
  Vec3 torque_B = nanVec3();
  Vec4 delta_thrust_N = nanVec4();
  Vec3 v_air_W = nanVec3();
  Vec3 parasitic_drag_W = nanVec3();  // F_p, part of force_W
};

// Samples produced by one physics step; a flag marks which are new.
struct SensorOutputs {
  bool has_imu = false;
  bool has_rotor_speed = false;
  bool has_odometry = false;
  ImuSample imu;
  RotorSpeedSample rotor_speed;
  OdometrySample odometry;
};

}  // namespace dapcf
