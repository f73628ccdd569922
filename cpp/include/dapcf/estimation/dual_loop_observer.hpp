#pragma once
// Dual-loop INDI observers, paper §III-B: the outer force observer (paper eq. (outer),
// force_observer.hpp), the inner torque observer (paper eq. (inner), torque_observer.hpp) and
// the disturbance intensity with its sliding-window peak (paper eq. (disturbance intensity),
// disturbance_intensity.hpp), composed into one component fed by the sensor messages of
// model/messages.hpp:
//   ImuSample (1 kHz)        specific force and gyro: the latest sample, time-aligned with the
//                             rotor telemetry (average_imu = true takes the mean of the samples
//                             since the last step instead: √2 less white noise, but a half-
//                             sample (0.5 ms) offset that pushes the torque step overshoot past
//                             5 % while the controller is fighting it),
//   RotorSpeedSample (500 Hz) rotor speeds in rpm, latest sample,
//   OdometrySample (100 Hz)   attitude and velocity for R and the drag term; between odometry
//                             samples (and over their latency) the attitude is propagated with
//                             the gyro and the velocity with R a_meas + g.
// step() runs at step_rate_hz (500 Hz) and is also the sample rate of every filter. Outputs:
// DisturbanceEstimate (f̂_ext_W [N], τ̂_ext_B [N·m], d, d̂_p) for the NMPC and the speed
// scheduler, FilteredSignals (ω_f, ω̇_f, t_f, τ_f) for the inner INDI rate loop.
//
// Hover-offset calibration (optional): startCalibration() averages the raw body-frame
// estimates over calibration_duration_s while the vehicle hovers in free air and subtracts the
// means from then on (removes accelerometer bias, thrust-coefficient and CoM-offset errors).
// The scope picks the components: the level trim (body-x/y force only) removes what the
// accelerometer's bias and misalignment put into f̂ at hover — a force the vehicle does not feel
// — and keeps the thrust error along body z and the CoM torque, which are real and which the
// MDNMPC and the INDI loop must go on compensating.
//
// Real-time contract: add*() and step() are noexcept and allocate nothing; non-finite or
// out-of-order samples are rejected with kInvalidInput and leave the state untouched.
#include "dapcf/core/status.hpp"
#include "dapcf/estimation/disturbance_intensity.hpp"
#include "dapcf/estimation/force_observer.hpp"
#include "dapcf/estimation/torque_observer.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"

namespace dapcf {

struct ObserverParams {
  double step_rate_hz = 500.0;          // rate of step(), sample rate of the filters [Hz]
  ForceObserverParams force;            // outer loop
  TorqueObserverParams torque;          // inner loop
  DisturbanceIntensityParams intensity;
  bool average_imu = false;             // true: mean of the IMU samples since the last step
  bool propagate_attitude = true;       // propagate odometry attitude/velocity with the IMU
  double calibration_duration_s = 1.0;  // hover-offset averaging window [s]
  double sensor_timeout_s = 0.1;        // a stream silent for longer makes step() kNotReady [s]
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("step_rate_hz", &ObserverParams::step_rate_hz, "rate of step(), sample rate of the filters [Hz]");
    v.field("force", &ObserverParams::force, "outer loop");
    v.field("torque", &ObserverParams::torque, "inner loop");
    v.field("intensity", &ObserverParams::intensity, "disturbance intensity d(t) and its window peak");
    v.field("average_imu", &ObserverParams::average_imu, "true: mean of the IMU samples since the last step");
    v.field("propagate_attitude", &ObserverParams::propagate_attitude, "propagate odometry attitude/velocity with the IMU");
    v.field("calibration_duration_s", &ObserverParams::calibration_duration_s, "hover-offset averaging window [s]");
    v.field("sensor_timeout_s", &ObserverParams::sensor_timeout_s, "a stream silent for longer makes step() kNotReady [s]");
  }
  // Throws ConfigError naming the field (nested fields as "force.cutoff_hz").
  void validate() const;
};

struct CalibrationScope {
  bool force_xy = true;   // body-x/y force offsets
  bool force_z = true;    // body-z force offset (thrust-coefficient and mass errors)
  bool torque = true;     // torque offsets (CoM offset)
  static CalibrationScope levelTrim() { return {true, false, false}; }
};

struct ObserverOutput {
  DisturbanceEstimate estimate;
  FilteredSignals filtered;
};

// Role: an observer of the external wrench fed by sensor messages.
class DisturbanceObserver {
 public:
  virtual ~DisturbanceObserver() = default;
  virtual void reset() = 0;
  virtual Status addImu(const ImuSample& s) noexcept = 0;
  virtual Status addRotorSpeed(const RotorSpeedSample& s) noexcept = 0;
  virtual Status addOdometry(const OdometrySample& s) noexcept = 0;
  virtual Status step(double t_s, ObserverOutput* out) noexcept = 0;
};

class DualLoopObserver final : public DisturbanceObserver {
 public:
  DualLoopObserver(const VehicleParams& vehicle, const ObserverParams& params);

  // Clears filters, held samples, the peak window and any running calibration; keeps the
  // calibrated offsets (clearCalibration() drops them).
  void reset() override;

  Status addImu(const ImuSample& s) noexcept override;
  Status addRotorSpeed(const RotorSpeedSample& s) noexcept override;
  Status addOdometry(const OdometrySample& s) noexcept override;

  // kNotReady until every stream has delivered (and while one is silent beyond
  // sensor_timeout_s: outputs then hold their last valid values); kInvalidInput for a
  // non-finite or decreasing t_s; kSaturated if an estimate was clamped; else kOk.
  Status step(double t_s, ObserverOutput* out) noexcept override;

  // Hover-offset calibration starting at the next step; finishes after calibration_duration_s.
  // Components outside the scope keep their offsets.
  void startCalibration(CalibrationScope scope = CalibrationScope{}) noexcept;
  void clearCalibration() noexcept;
  // Restores offsets from an earlier calibration (e.g. a previous flight with the same IMU);
  // non-finite offsets are rejected.
  Status setCalibration(const Vec3& force_offset_B, const Vec3& torque_offset_B) noexcept;
  bool calibrating() const noexcept { return calibrating_; }
  bool calibrated() const noexcept { return calibrated_; }
  const Vec3& forceOffsetB() const noexcept { return force_.offsetB(); }
  const Vec3& torqueOffsetB() const noexcept { return torque_.offsetB(); }

  const ObserverParams& params() const noexcept { return p_; }
  // Attitude and velocity used in the last step (odometry, propagated).
  const Vec4& attitude() const noexcept { return q_WB_; }
  const Vec3& velocity() const noexcept { return v_W_; }

 private:
  void propagate(double t_s, const Vec3& gyro_B, const Vec3& specific_force_B) noexcept;

  ObserverParams p_;
  double gravity_;
  ForceObserver force_;
  TorqueObserver torque_;
  DisturbanceIntensity intensity_;

  // Held sensor data.
  Vec3 imu_f_sum_ = Vec3::Zero(), imu_w_sum_ = Vec3::Zero();
  int imu_count_ = 0;
  ImuSample imu_last_;
  RotorSpeedSample rpm_last_;
  double odom_last_t_ = kNaN;
  Vec4 q_WB_ = nanVec4();
  Vec3 v_W_ = nanVec3();
  double t_att_ = kNaN;  // time q_WB_ and v_W_ refer to

  double t_last_step_ = kNaN;
  ObserverOutput last_;

  bool calibrating_ = false, calibrated_ = false;
  CalibrationScope cal_scope_;
  double cal_start_ = kNaN;
  Vec3 cal_f_sum_ = Vec3::Zero(), cal_tau_sum_ = Vec3::Zero();
  int cal_count_ = 0;
};

}  // namespace dapcf
