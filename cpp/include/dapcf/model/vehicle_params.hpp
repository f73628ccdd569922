#pragma once
// Vehicle parameters: paper Table I plus the defaults of DESIGN §2 that the paper leaves open.
// Built from configs/vehicles/*.yaml by Python with the same field names.
#include "dapcf/core/types.hpp"

namespace dapcf {

// How rotor thrust follows its command. The paper (and the MDNMPC model) lag thrust itself;
// ESCs and RotorPy lag rotor speed, T = k_n Ω².
enum class MotorModel { kThrustLag = 0, kSpeedLag = 1 };

struct VehicleParams {
  double mass_kg = 1.05;                                  // m, Table I
  Vec3 inertia_kg_m2 = Vec3(4.77e-3, 5.26e-3, 5.44e-3);   // diag J, Table I
  double yaw_torque_coeff_m = 0.015;                      // k_t: yaw torque per newton of thrust
  double motor_time_constant_s = 0.035;                   // σ, Table I
  double arm_length_m = 0.25;                             // l of M_t (motor-to-motor diagonal, DESIGN §2)
  double thrust_coeff_N_per_rpm2 = 1.51e-8;               // k_n, T = k_n Ω², Ω in rpm
  Vec3 rotor_drag_kg_s = Vec3(0.48, 0.50, 0.65);          // diag Γ, paper eq. (1)
  double rotor_thrust_min_N = 0.1;                        // per-rotor command bounds (DESIGN §2)
  double rotor_thrust_max_N = 8.0;
  double yaw_rate_max_rad_s = 2.0;
  double propeller_radius_m = 0.0635;                     // 5-inch propellers
  double rotor_plane_offset_m = 0.02;                     // rotor plane above the CoM
  double collision_radius_m = 0.195;                      // collision cylinder (0.39 m overall width)
  double collision_height_m = 0.12;
  double gravity_m_s2 = 9.81;
  MotorModel motor_model = MotorModel::kThrustLag;

  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("mass_kg", &VehicleParams::mass_kg, "m, Table I");
    v.field("inertia_kg_m2", &VehicleParams::inertia_kg_m2, "diag J, Table I");
    v.field("yaw_torque_coeff_m", &VehicleParams::yaw_torque_coeff_m, "k_t: yaw torque per newton of thrust");
    v.field("motor_time_constant_s", &VehicleParams::motor_time_constant_s, "σ, Table I");
    v.field("arm_length_m", &VehicleParams::arm_length_m, "l of M_t (motor-to-motor diagonal, DESIGN §2)");
    v.field("thrust_coeff_N_per_rpm2", &VehicleParams::thrust_coeff_N_per_rpm2, "k_n, T = k_n Ω², Ω in rpm");
    v.field("rotor_drag_kg_s", &VehicleParams::rotor_drag_kg_s, "diag Γ, paper eq. (1)");
    v.field("rotor_thrust_min_N", &VehicleParams::rotor_thrust_min_N, "per-rotor command bounds (DESIGN §2)");
    v.field("rotor_thrust_max_N", &VehicleParams::rotor_thrust_max_N, "upper per-rotor thrust command bound, N (DESIGN §2)");
    v.field("yaw_rate_max_rad_s", &VehicleParams::yaw_rate_max_rad_s, "largest commanded yaw rate, rad/s");
    v.field("propeller_radius_m", &VehicleParams::propeller_radius_m, "5-inch propellers");
    v.field("rotor_plane_offset_m", &VehicleParams::rotor_plane_offset_m, "rotor plane above the CoM");
    v.field("collision_radius_m", &VehicleParams::collision_radius_m, "collision cylinder (0.39 m overall width)");
    v.field("collision_height_m", &VehicleParams::collision_height_m, "height of the collision cylinder, m");
    v.field("gravity_m_s2", &VehicleParams::gravity_m_s2, "gravitational acceleration g, m/s²");
    v.field("motor_model", &VehicleParams::motor_model, "motor dynamics: first-order thrust lag (paper) or rotor-speed lag");
  }
  // Throws ConfigError naming the first field out of bounds.
  void validate() const;

  double hoverThrustPerRotorN() const { return mass_kg * gravity_m_s2 / 4.0; }
};

}  // namespace dapcf
