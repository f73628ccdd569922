#pragma once
// Emergency descent without position feedback (odometry lost): the attitude is propagated from
// the last estimate with the gyro alone, q ← q ⊗ exp(ω dt / 2), and the vehicle is levelled by
// a reduced-attitude rate law while it sinks on a fixed fraction of the hover thrust:
//   e = e3 × (Rᵀ e3)                   (B frame; zero when the body z axis points up)
//   ω_des = K_R ∘ e,  ω_des,z = 0,      T = ratio · m g
//   τ = J K_ω (ω_des − ω) + ω × J ω,    thrust_ff = M_t⁻¹ [T; τ]
// The torque is folded into the rotor thrusts so a pass-through rate loop, which needs no
// filtered signals, can fly it. Without a measured rate (no gyro, no odometry) τ = 0: a rate
// law on an unmeasured rate would be a constant torque.
//
// With what is left of the sensors (step(EmergencySensors)), the law brakes instead of only
// levelling: the velocity comes from fresh odometry, else from the last good estimate
// integrated with the accelerometer, v ← v + (R f_B − g e3) dt; the attitude from fresh
// odometry, else from the gyro. Odometry without a position (refused as a jump) still gives
// the velocity and attitude, and the position is dead-reckoned on that velocity. With a velocity it commands
//   a_des,xy = −k_v v_xy − k_p (p_xy − p_hold,xy)   (p: fresh odometry's, else dead-reckoned)
//   a_des,z  = k_v (−v_descent − v_z)
// and tilts the thrust toward m (a_des + g e3) − f̂_ext,z e3 (the vertical part of the last
// good disturbance estimate, frozen at the start: the tunnel's steady floor/ceiling force of
// ≈ 2 N; its lateral part is turbulence that changes sign within 0.1 s, so the stiff position
// hold answers it instead; tilt at most max_tilt_rad), collective its
// projection on the body z axis: the vehicle stops where it is and sinks slowly to the floor.
// In a corridor (EmergencySensors::along_W, its axis where the vehicle is) the tilt budget goes
// to the brake across the axis first and the rest along it: the walls are a vehicle radius and
// a few centimetres away, the free length ahead and behind is not. Scaled as one vector, a
// 0.6 m/s brake along the axis took most of the tilt and left a 0.2 m/s drift toward a wall
// unanswered (the 200 ms link stalls, docs/faults.md).
// p_hold is the position at the start, kept while the position is tracked (odometry or dead
// reckoning); once the track is lost (no velocity) the hold is lost too, and odometry that
// returns sets it where the vehicle then is.
// Without any velocity (every stream lost) it levels and sinks on descent_thrust_ratio.
#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct EmergencyDescentParams {
  double descent_thrust_ratio = 0.92;            // collective / hover collective
  Vec3 attitude_gain_1_s = Vec3(8.0, 8.0, 3.0);  // K_R (the fallback controller's)
  double rate_gain_1_s = 20.0;                   // K_ω of the folded torque
  // k_v, k_p: critically damped at 4 rad/s, stiff enough that the tunnel's ≈ 1 N lateral
  // turbulence moves the hold by centimetres (1 m/s² / 16 s⁻² ≈ 6 cm), slow against the
  // attitude loop (K_R 8 s⁻¹)
  double brake_gain_1_s = 8.0;
  double hold_gain_1_s2 = 16.0;
  // Sink rate with a velocity, below the 0.5 m/s touchdown speed. Measured with the fault
  // campaign (docs/faults.md): 0.4 m/s halved the lasting odometry faults' wall contacts but
  // put vehicles that recovered from a 0.5 s outage onto the floor.
  double descent_speed_m_s = 0.2;
  double max_tilt_rad = 0.35;     // ≈ 20°: a 3.6 m/s² brake
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("descent_thrust_ratio", &EmergencyDescentParams::descent_thrust_ratio, "collective / hover collective");
    v.field("attitude_gain_1_s", &EmergencyDescentParams::attitude_gain_1_s, "K_R (the fallback controller's)");
    v.field("rate_gain_1_s", &EmergencyDescentParams::rate_gain_1_s, "K_ω of the folded torque");
    v.field("brake_gain_1_s", &EmergencyDescentParams::brake_gain_1_s, "k_v: velocity → acceleration of the brake, 1/s");
    v.field("hold_gain_1_s2", &EmergencyDescentParams::hold_gain_1_s2, "k_p: position hold (fresh odometry, else dead-reckoned), 1/s²");
    v.field("descent_speed_m_s", &EmergencyDescentParams::descent_speed_m_s, "sink rate when a velocity is known, m/s");
    v.field("max_tilt_rad", &EmergencyDescentParams::max_tilt_rad, "largest tilt of the brake, rad");
  }
  void validate() const;
};

// What the emergency law still has; NaN marks a lost stream (stale or unusable).
struct EmergencySensors {
  Vec3 gyro_B = nanVec3();
  Vec3 specific_force_B = nanVec3();
  // Fresh, finite odometry (world frame).
  Vec3 p_W = nanVec3();
  Vec3 v_W = nanVec3();
  Vec4 q_WB = nanVec4();
  Vec3 w_B = nanVec3();
  // The corridor's axis where the vehicle is (horizontal part used; NaN: no corridor).
  Vec3 along_W = nanVec3();
};

class EmergencyDescent {
 public:
  EmergencyDescent(const VehicleParams& vehicle, const EmergencyDescentParams& params);
  // Starts from this attitude estimate (unit quaternion w, x, y, z; level if not finite).
  void reset(const Vec4& q_WB);
  // ... and from the last good estimate's position and velocity (either may be NaN).
  // accel_bias_W: what the accelerometer reads beyond the true acceleration (world frame; the
  // runtime learns it against odometry while that is good), removed from the dead reckoning.
  void reset(const Vec4& q_WB, const Vec3& p_W, const Vec3& v_W, const Vec3& f_ext_W = nanVec3(),
             const Vec3& accel_bias_W = Vec3::Zero());
  void stop() { started_ = false; }
  bool active() const { return started_; }
  // One step with what is left of the sensors (brake, hold, slow descent; see above).
  Status step(double t_s, const EmergencySensors& in, double dt_s, RateCommand* out) noexcept;
  // One step of dt_s with the latest gyro sample (not finite: attitude kept, no torque).
  Status step(double t_s, const Vec3& gyro_B, double dt_s, RateCommand* out) noexcept;
  const Vec4& attitude() const { return q_WB_; }
  const Vec3& velocity() const { return v_W_; }
  // Position: fresh odometry's, else dead-reckoned with the velocity (NaN: unknown).
  const Vec3& position() const { return p_W_; }


 private:
  // Turns the body z axis toward z_des_W with the collective; the torque folded into thrust_ff
  // (none when gyro_B is not finite).
  Status command(double t_s, const Vec3& z_des_W, double collective_N, const Vec3& gyro_B, RateCommand* out) noexcept;
  VehicleParams v_;
  EmergencyDescentParams p_;
  Allocation alloc_;
  Vec4 q_WB_ = Vec4(1, 0, 0, 0);
  Vec3 v_W_ = nanVec3();     // velocity (odometry or dead reckoning); NaN: unknown
  Vec3 p_W_ = nanVec3();     // position, likewise
  Vec3 f_ext_W_ = Vec3::Zero();  // disturbance feedforward (the last good estimate)
  Vec3 accel_bias_W_ = Vec3::Zero();
  Vec3 hold_W_ = nanVec3();  // where the brake holds (the last good position)
  bool started_ = false;
};

}  // namespace dapcf
