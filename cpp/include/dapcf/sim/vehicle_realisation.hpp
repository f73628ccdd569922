#pragma once
// The vehicle realisation: the plant the simulator flies is not the nominal model. Per flight
// and seed it draws its own parameters around the nominal VehicleParams (the controller,
// observers and planner keep the nominal ones):
//   m, J (payload, battery placement), Γ (rotor drag), the centre-of-mass offset c_B;
//   per rotor i: thrust coefficient k_n,i (propeller spread), motor gain e_i (rotor speed per
//   command: ESC/Kv spread), time constant σ_i, yaw-torque coefficient k_t,i, position r_i and
//   thrust axis n_i (arm and motor-mount tolerance);
//   the battery's state of charge and internal resistance, and the IMU's errors (sensors.hpp).
// Rotor i turns a command u_i (nominal thrust units: the firmware maps it to a speed through the
// nominal k_n) into the steady thrust
//   ū_i = (k_n,i / k_n) e_i² (V_cell / V_ref)² u_i,
// rotor speed ∝ supply voltage at a fixed throttle and thrust ∝ speed², so thrust per command
// ∝ V² (Podhradský et al., "Battery state-of-charge based altitude controller for small, low
// cost multirotor UAVs", J. Intell. Robot. Syst. 2014). The lag of the nominal motor model acts
// with σ_i on ū_i. The thrusts act along n_i at r_i − c_B:
//   F_B = Σ t_i n_i,   τ_B = Σ (r_i − c_B) × t_i n_i + s_i k_t,i t_i n_i.
// The pack: V_cell = OCV(SoC) − I R, OCV from the fitted LiPo curve of Chen & Rincón-Mora (IEEE
// Trans. Energy Convers. 21(2), 2006): OCV = −1.031 e^(−35 SoC) + 3.685 + 0.2156 SoC
// − 0.1178 SoC² + 0.3201 SoC³ V; the current draws the power P = P_hover (Σ t_i / m g)^(3/2)
// (momentum theory: induced power ∝ T^(3/2)) and SoC falls by I dt / capacity.
#include <cstdint>

#include "dapcf/core/types.hpp"
#include "dapcf/model/dynamics.hpp"
#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/sim/sensors.hpp"

namespace dapcf {

struct BatteryProfile {
  bool enabled = false;                        // false: the supply holds V_ref (no sag)
  int cells_series = 4;                        // 4S pack of a 5-inch quadrotor
  double capacity_Ah = 1.5;
  double cell_resistance_ohm = 0.010;          // mean internal resistance per cell
  double cell_resistance_rel_std = 0.0;        // relative spread of the resistance
  double initial_soc_min = 1.0;                // SoC at take-off, drawn uniform in [min, max]
  double initial_soc_max = 1.0;
  double hover_power_W = 230.0;                // electrical power at thrust = nominal weight
  double reference_cell_voltage_V = 3.9;       // loaded cell voltage at which k_n was identified
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("enabled", &BatteryProfile::enabled, "model the pack's voltage sag (false: the supply holds the reference voltage)");
    v.field("cells_series", &BatteryProfile::cells_series, "cells in series (4S: 4)");
    v.field("capacity_Ah", &BatteryProfile::capacity_Ah, "pack capacity, Ah");
    v.field("cell_resistance_ohm", &BatteryProfile::cell_resistance_ohm, "mean internal resistance per cell, Ω");
    v.field("cell_resistance_rel_std", &BatteryProfile::cell_resistance_rel_std, "relative std of the internal resistance");
    v.field("initial_soc_min", &BatteryProfile::initial_soc_min, "lowest state of charge at take-off (drawn uniform in [min, max])");
    v.field("initial_soc_max", &BatteryProfile::initial_soc_max, "highest state of charge at take-off");
    v.field("hover_power_W", &BatteryProfile::hover_power_W, "electrical power drawn at a total thrust equal to the nominal weight, W");
    v.field("reference_cell_voltage_V", &BatteryProfile::reference_cell_voltage_V, "loaded cell voltage at which the nominal thrust coefficient holds, V");
  }
  void validate() const;
};

// Spreads of one named profile (configs/realisations.yaml). Relative spreads are standard
// deviations of a normal clipped at ±3σ; all zero (the default): the nominal vehicle exactly.
struct RealisationProfile {
  double mass_rel_std = 0.0;
  double inertia_rel_std = 0.0;                // per axis
  double com_offset_std_m = 0.0;               // per body axis x, y (z moves no torque here)
  double thrust_coeff_rel_std = 0.0;           // per rotor
  double motor_gain_rel_std = 0.0;             // per rotor
  double motor_time_constant_rel_std = 0.0;    // per rotor
  double yaw_torque_coeff_rel_std = 0.0;       // per rotor
  double arm_position_std_m = 0.0;             // per rotor and axis x, y
  double rotor_tilt_std_rad = 0.0;             // per rotor, about body x and y
  double rotor_drag_rel_std = 0.0;             // per axis of Γ
  BatteryProfile battery;
  ImuErrorParams imu;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("mass_rel_std", &RealisationProfile::mass_rel_std, "relative std of the mass");
    v.field("inertia_rel_std", &RealisationProfile::inertia_rel_std, "relative std of each principal inertia");
    v.field("com_offset_std_m", &RealisationProfile::com_offset_std_m, "std of the centre-of-mass offset along body x and y, m");
    v.field("thrust_coeff_rel_std", &RealisationProfile::thrust_coeff_rel_std, "relative std of each rotor's thrust coefficient k_n (propeller spread)");
    v.field("motor_gain_rel_std", &RealisationProfile::motor_gain_rel_std, "relative std of each rotor's speed per command (motor Kv and ESC spread)");
    v.field("motor_time_constant_rel_std", &RealisationProfile::motor_time_constant_rel_std, "relative std of each rotor's time constant σ");
    v.field("yaw_torque_coeff_rel_std", &RealisationProfile::yaw_torque_coeff_rel_std, "relative std of each rotor's yaw-torque coefficient k_t");
    v.field("arm_position_std_m", &RealisationProfile::arm_position_std_m, "std of each rotor's position along body x and y, m");
    v.field("rotor_tilt_std_rad", &RealisationProfile::rotor_tilt_std_rad, "std of each rotor axis' tilt about body x and y, rad");
    v.field("rotor_drag_rel_std", &RealisationProfile::rotor_drag_rel_std, "relative std of each diagonal entry of Γ");
    v.field("battery", &RealisationProfile::battery, "battery pack and its voltage sag");
    v.field("imu", &RealisationProfile::imu, "IMU errors (ICM-42688-P datasheet)");
  }
  void validate() const;
};

// One drawn plant.
struct VehicleRealisation {
  VehicleParams body;                          // nominal with the drawn m, J, Γ
  Vec3 com_offset_B_m = Vec3::Zero();
  Vec4 thrust_coeff_N_per_rpm2 = Vec4::Zero();
  Vec4 motor_gain = Vec4::Ones();
  Vec4 motor_time_constant_s = Vec4::Zero();
  Vec4 yaw_torque_coeff_m = Vec4::Zero();
  Eigen::Matrix<double, 3, 4> rotor_position_B_m = Eigen::Matrix<double, 3, 4>::Zero();
  Eigen::Matrix<double, 3, 4> rotor_axis_B = Eigen::Matrix<double, 3, 4>::Zero();
  BatteryProfile battery;
  double initial_soc = 1.0;
  double cell_resistance_ohm = 0.0;
  ImuErrors imu;
};

// The nominal vehicle as a realisation (what an all-zero profile draws).
VehicleRealisation nominalRealisation(const VehicleParams& nominal);
// Deterministic in (nominal, profile, seed); the seed is the flight's, salted here so the draw
// does not share a stream with the sensors or the world.
VehicleRealisation drawRealisation(const VehicleParams& nominal, const RealisationProfile& profile, std::uint64_t seed);

// Open-circuit voltage of one LiPo cell (Chen & Rincón-Mora 2006), V; SoC clamped to [0, 1].
double lipoOpenCircuitVoltage(double soc);

// The pack: state of charge, loaded voltage, current.
class Battery {
 public:
  void reset(const VehicleRealisation& r, double nominal_weight_N);
  // Draws the power for total rotor thrust T_N over dt; returns (V_cell / V_ref)².
  double step(double total_thrust_N, double dt_s) noexcept;
  double thrustFactor() const { return factor_; }
  double soc() const { return soc_; }
  double cellVoltageV() const { return v_cell_; }
  double currentA() const { return current_; }

 private:
  BatteryProfile p_;
  double resistance_ = 0.0, weight_N_ = 1.0, soc_ = 1.0, v_cell_ = 0.0, current_ = 0.0, factor_ = 1.0;
};

// The plant's dynamics: the nominal model's rigid body with the drawn m, J, Γ, and the per-rotor
// differences of the header comment as state-dependent extra wrench and motor rows. With the
// nominal realisation every extra term is an exact zero and rk4Step equals QuadrotorModel's.
class RealisedPlant {
 public:
  explicit RealisedPlant(const VehicleRealisation& r);

  const VehicleRealisation& realisation() const { return r_; }
  const QuadrotorModel& body() const { return body_; }
  // Steady thrust per command of each rotor at the battery factor (V_cell/V_ref)².
  Vec4 commandGain(double battery_factor) const noexcept { return gain_ * battery_factor; }
  // ẋ with the effective rotor targets ū (commandGain ⊙ u).
  StateVector derivative(const StateVector& x, const Vec4& u_eff, const ExternalWrench& w) const noexcept;
  StateVector rk4Step(const StateVector& x, const Vec4& u_eff, const ExternalWrench& w, double dt) const noexcept;

 private:
  VehicleRealisation r_;
  QuadrotorModel body_;
  Vec4 gain_;
  Eigen::Matrix<double, 3, 4> d_force_B_;   // F_B − e3 1ᵀ (per unit rotor thrust)
  Eigen::Matrix<double, 3, 4> d_torque_B_;  // realised torque matrix − nominal M_t rows 1..3
};

}  // namespace dapcf
