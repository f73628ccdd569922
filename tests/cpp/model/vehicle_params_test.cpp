#include "dapcf/model/vehicle_params.hpp"

#include <gtest/gtest.h>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(VehicleParams, DefaultsAreThePaperVehicle) {
  VehicleParams p;
  EXPECT_NO_THROW(p.validate());
  EXPECT_DOUBLE_EQ(p.mass_kg, 1.05);
  EXPECT_DOUBLE_EQ(p.motor_time_constant_s, 0.035);
  EXPECT_DOUBLE_EQ(p.thrust_coeff_N_per_rpm2, 1.51e-8);
}

TEST(VehicleParams, ErrorsNameTheField) {
  VehicleParams p;
  p.mass_kg = -1.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "mass_kg");
  }
  p = VehicleParams{};
  p.rotor_thrust_max_N = 2.0;  // cannot lift 1.05 kg
  EXPECT_THROW(p.validate(), ConfigError);
  p = VehicleParams{};
  p.inertia_kg_m2 = Vec3(1e-3, 1e-3, 5e-3);
  EXPECT_THROW(p.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
