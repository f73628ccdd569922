#include "dapcf/model/vehicle_params.hpp"

#include "dapcf/core/error.hpp"

namespace dapcf {

void VehicleParams::validate() const {
  requirePositive("mass_kg", mass_kg);
  requireAllPositive("inertia_kg_m2", inertia_kg_m2);
  // A rigid body's principal moments obey the triangle inequality.
  const Vec3& j = inertia_kg_m2;
  if (j.x() + j.y() < j.z() || j.y() + j.z() < j.x() || j.x() + j.z() < j.y())
    throw ConfigError("inertia_kg_m2", "principal moments violate the triangle inequality");
  requirePositive("yaw_torque_coeff_m", yaw_torque_coeff_m);
  requirePositive("motor_time_constant_s", motor_time_constant_s);
  requirePositive("arm_length_m", arm_length_m);
  requirePositive("thrust_coeff_N_per_rpm2", thrust_coeff_N_per_rpm2);
  requireAllNonNegative("rotor_drag_kg_s", rotor_drag_kg_s);
  requireNonNegative("rotor_thrust_min_N", rotor_thrust_min_N);
  requirePositive("rotor_thrust_max_N", rotor_thrust_max_N);
  if (!(rotor_thrust_max_N > rotor_thrust_min_N))
    throw ConfigError("rotor_thrust_max_N", "must be > rotor_thrust_min_N (" + detail::str(rotor_thrust_min_N) + ")");
  requirePositive("gravity_m_s2", gravity_m_s2);
  if (!(4.0 * rotor_thrust_max_N > mass_kg * gravity_m_s2))
    throw ConfigError("rotor_thrust_max_N", "four rotors at the maximum cannot lift mass_kg * gravity_m_s2");
  requirePositive("yaw_rate_max_rad_s", yaw_rate_max_rad_s);
  requirePositive("propeller_radius_m", propeller_radius_m);
  requireInRange("rotor_plane_offset_m", rotor_plane_offset_m, -0.5, 0.5);
  requirePositive("collision_radius_m", collision_radius_m);
  requirePositive("collision_height_m", collision_height_m);
  if (motor_model != MotorModel::kThrustLag && motor_model != MotorModel::kSpeedLag)
    throw ConfigError("motor_model", "must be thrust_lag or speed_lag");
}

}  // namespace dapcf
