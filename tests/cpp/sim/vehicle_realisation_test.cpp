#include "dapcf/sim/vehicle_realisation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"
#include "dapcf/sim/simulator.hpp"

namespace dapcf {
namespace {

constexpr int kDraws = 4000;

// A profile with every spread on, at the `typical` values of configs/realisations.yaml.
RealisationProfile typicalProfile() {
  RealisationProfile p;
  p.mass_rel_std = 0.02;
  p.inertia_rel_std = 0.05;
  p.com_offset_std_m = 0.004;
  p.thrust_coeff_rel_std = 0.03;
  p.motor_gain_rel_std = 0.02;
  p.motor_time_constant_rel_std = 0.10;
  p.yaw_torque_coeff_rel_std = 0.05;
  p.arm_position_std_m = 0.001;
  p.rotor_tilt_std_rad = 0.0087;
  p.rotor_drag_rel_std = 0.10;
  p.battery.enabled = true;
  p.battery.initial_soc_min = 0.8;
  p.battery.initial_soc_max = 1.0;
  p.battery.cell_resistance_rel_std = 0.15;
  p.imu.accel_scale_factor_std = p.imu.gyro_scale_factor_std = 0.005;
  p.imu.accel_cross_axis_std = p.imu.gyro_cross_axis_std = 0.0125;
  p.imu.accel_bias_temp_coeff_m_s2_K = 1.471e-3;
  p.imu.gyro_bias_temp_coeff_rad_s_K = 8.727e-5;
  p.imu.scale_temp_coeff_per_K = 5e-5;
  p.imu.temperature_change_std_K = 5.0;
  return p;
}

std::vector<VehicleRealisation> draws(const RealisationProfile& p) {
  std::vector<VehicleRealisation> out;
  for (int s = 0; s < kDraws; ++s) out.push_back(drawRealisation(VehicleParams{}, p, static_cast<std::uint64_t>(s)));
  return out;
}

struct Stats {
  double mean = 0.0, std = 0.0, max_abs = 0.0;
};

Stats statsOf(const std::vector<double>& x) {
  Stats s;
  for (double v : x) s.mean += v;
  s.mean /= x.size();
  for (double v : x) {
    s.std += (v - s.mean) * (v - s.mean);
    s.max_abs = std::max(s.max_abs, std::abs(v));
  }
  s.std = std::sqrt(s.std / (x.size() - 1));
  return s;
}

// A normal clipped at ±3σ has std 0.9866σ; with n = 4000 samples the sample std is within ±5 %
// and the mean within ±0.08σ (both ≈ 4.5 standard errors: about 150 such checks run).
void expectClippedNormal(const std::vector<double>& x, double sigma, const char* what) {
  const Stats s = statsOf(x);
  EXPECT_NEAR(s.std, 0.9866 * sigma, 0.05 * sigma) << what;
  EXPECT_NEAR(s.mean, 0.0, 0.08 * sigma) << what;
  EXPECT_LE(s.max_abs, 3.0 * sigma * (1 + 1e-12)) << what;
  EXPECT_GT(s.max_abs, 2.5 * sigma) << what;  // the tails are there
}

std::vector<double> collect(const std::vector<VehicleRealisation>& rs, const std::function<double(const VehicleRealisation&)>& f) {
  std::vector<double> out;
  for (const auto& r : rs) out.push_back(f(r));
  return out;
}

TEST(VehicleRealisation, ZeroProfileIsTheNominalVehicleAndDrawsAreDeterministic) {
  const VehicleParams v;
  const VehicleRealisation r = drawRealisation(v, RealisationProfile{}, 7);
  EXPECT_EQ(r.body.mass_kg, v.mass_kg);
  EXPECT_EQ(r.body.inertia_kg_m2, v.inertia_kg_m2);
  EXPECT_EQ(r.body.rotor_drag_kg_s, v.rotor_drag_kg_s);
  EXPECT_EQ(r.thrust_coeff_N_per_rpm2, Vec4::Constant(v.thrust_coeff_N_per_rpm2));
  EXPECT_EQ(r.motor_gain, Vec4::Ones());
  EXPECT_EQ(r.com_offset_B_m, Vec3::Zero());
  EXPECT_EQ(r.imu.accel_matrix, Mat3::Identity());
  EXPECT_FALSE(r.battery.enabled);

  const RealisationProfile p = typicalProfile();
  const VehicleRealisation a = drawRealisation(v, p, 42), b = drawRealisation(v, p, 42), c = drawRealisation(v, p, 43);
  EXPECT_EQ(a.body.mass_kg, b.body.mass_kg);
  EXPECT_EQ(a.thrust_coeff_N_per_rpm2, b.thrust_coeff_N_per_rpm2);
  EXPECT_EQ(a.imu.gyro_matrix, b.imu.gyro_matrix);
  EXPECT_NE(a.body.mass_kg, c.body.mass_kg);
  EXPECT_NE(a.thrust_coeff_N_per_rpm2, c.thrust_coeff_N_per_rpm2);
}

TEST(VehicleRealisation, NominalPlantStepsBitForBitLikeTheModel) {
  for (MotorModel mm : {MotorModel::kThrustLag, MotorModel::kSpeedLag}) {
    VehicleParams v;
    v.motor_model = mm;
    const QuadrotorModel model(v);
    const RealisedPlant plant(nominalRealisation(v));
    StateVector x = VehicleState::hover(Vec3(0.1, -0.2, 1.0), v.hoverThrustPerRotorN()).toVector();
    x.segment<4>(sx::kQ) = Vec4(0.98, 0.1, -0.12, 0.1).normalized();
    x.segment<3>(sx::kV) = Vec3(0.5, -0.3, 0.2);
    x.segment<3>(sx::kW) = Vec3(0.4, -0.7, 0.3);
    x.segment<4>(sx::kT) = Vec4(2.1, 2.9, 2.4, 2.7);
    ExternalWrench w;
    w.f_ext_W = Vec3(0.3, -0.1, 0.8);
    w.tau_ext_B = Vec3(0.01, 0.02, -0.005);
    const Vec4 u(3.0, 2.0, 2.6, 2.4);
    StateVector xm = x, xp = x;
    for (int k = 0; k < 200; ++k) {
      xm = model.rk4Step(xm, u, w, 1e-3);
      xp = plant.rk4Step(xp, plant.commandGain(1.0).cwiseProduct(u), w, 1e-3);
    }
    for (int i = 0; i < kNx; ++i) EXPECT_EQ(xm(i), xp(i)) << "state " << i;
  }
}

TEST(VehicleRealisation, ExactSimulatorFliesTheNominalModelAndTypicalDiffers) {
  const VehicleParams v;
  SimulatorParams exact;
  exact.sensors_enabled = false;
  SimulatorParams typical = exact;
  typical.realisation = typicalProfile();
  Simulator a(v, exact), b(v, typical);
  const VehicleState s0 = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN());
  a.reset(s0, 3);
  b.reset(s0, 3);
  const QuadrotorModel model(v);
  StateVector x = s0.toVector();
  const Vec4 u = Vec4::Constant(v.hoverThrustPerRotorN());
  a.setRotorCommand(u);
  b.setRotorCommand(u);
  for (int k = 0; k < 500; ++k) {
    ASSERT_EQ(a.step(), Status::kOk);
    ASSERT_EQ(b.step(), Status::kOk);
    x = model.rk4Step(x, u, ExternalWrench{}, a.dt());
  }
  const StateVector xa = a.state().toVector();
  for (int i = 0; i < kNx; ++i) EXPECT_EQ(xa(i), x(i)) << "state " << i;
  // The drawn plant drifts away from the nominal hover under the nominal hover command.
  EXPECT_GT((b.state().p_W - a.state().p_W).norm(), 1e-3);
  // Both simulators keep the nominal model; only the plant differs.
  EXPECT_EQ(b.model().params().mass_kg, v.mass_kg);
  EXPECT_EQ(b.model().params().inertia_kg_m2, v.inertia_kg_m2);
  EXPECT_NE(b.realisation().body.mass_kg, v.mass_kg);
  EXPECT_EQ(a.realisation().body.mass_kg, v.mass_kg);
}

TEST(VehicleRealisation, MassInertiaAndDragFollowTheirProfile) {
  const RealisationProfile p = typicalProfile();
  const auto rs = draws(p);
  const VehicleParams v;
  expectClippedNormal(collect(rs, [&](const auto& r) { return r.body.mass_kg / v.mass_kg - 1.0; }), p.mass_rel_std, "mass");
  for (int a = 0; a < 3; ++a) {
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.body.inertia_kg_m2(a) / v.inertia_kg_m2(a) - 1.0; }),
                        p.inertia_rel_std, "inertia");
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.body.rotor_drag_kg_s(a) / v.rotor_drag_kg_s(a) - 1.0; }),
                        p.rotor_drag_rel_std, "rotor drag");
  }
  for (int a = 0; a < 2; ++a)
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.com_offset_B_m(a); }), p.com_offset_std_m, "CoM offset");
  EXPECT_EQ(statsOf(collect(rs, [&](const auto& r) { return r.com_offset_B_m.z(); })).max_abs, 0.0);
}

TEST(VehicleRealisation, RotorsFollowTheirProfile) {
  const RealisationProfile p = typicalProfile();
  const auto rs = draws(p);
  const VehicleParams v;
  const Allocation alloc(v);
  for (int i = 0; i < 4; ++i) {
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.thrust_coeff_N_per_rpm2(i) / v.thrust_coeff_N_per_rpm2 - 1.0; }),
                        p.thrust_coeff_rel_std, "k_n");
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.motor_gain(i) - 1.0; }), p.motor_gain_rel_std, "motor gain");
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.motor_time_constant_s(i) / v.motor_time_constant_s - 1.0; }),
                        p.motor_time_constant_rel_std, "sigma");
    expectClippedNormal(collect(rs, [&](const auto& r) { return r.yaw_torque_coeff_m(i) / v.yaw_torque_coeff_m - 1.0; }),
                        p.yaw_torque_coeff_rel_std, "k_t");
    for (int a = 0; a < 2; ++a)
      expectClippedNormal(collect(rs, [&](const auto& r) { return r.rotor_position_B_m(a, i) - alloc.rotorPositionB(i)(a); }),
                          p.arm_position_std_m, "arm");
    // Tilt about x and y, each N(0, σ): the axis' x component is sin(ty), y is −sin(tx) cos(ty).
    expectClippedNormal(collect(rs, [&](const auto& r) { return std::asin(r.rotor_axis_B(0, i)); }), p.rotor_tilt_std_rad, "tilt");
  }
}

TEST(VehicleRealisation, BatteryFollowsItsProfile) {
  const RealisationProfile p = typicalProfile();
  const auto rs = draws(p);
  const Stats soc = statsOf(collect(rs, [&](const auto& r) { return r.initial_soc; }));
  // Uniform on [0.8, 1.0]: mean 0.9, std 0.2/√12 = 0.0577.
  EXPECT_NEAR(soc.mean, 0.9, 0.003);
  EXPECT_NEAR(soc.std, 0.2 / std::sqrt(12.0), 0.003);
  double lo = 1.0, hi = 0.0;
  for (const auto& r : rs) lo = std::min(lo, r.initial_soc), hi = std::max(hi, r.initial_soc);
  EXPECT_GE(lo, 0.8);
  EXPECT_LE(hi, 1.0);
  EXPECT_LT(lo, 0.801);
  EXPECT_GT(hi, 0.999);
  expectClippedNormal(collect(rs, [&](const auto& r) { return r.cell_resistance_ohm / p.battery.cell_resistance_ohm - 1.0; }),
                      p.battery.cell_resistance_rel_std, "resistance");
}

TEST(VehicleRealisation, ImuErrorsFollowTheirProfile) {
  const RealisationProfile p = typicalProfile();
  const auto rs = draws(p);
  expectClippedNormal(collect(rs, [&](const auto& r) { return r.imu.temperature_change_K; }),
                      p.imu.temperature_change_std_K, "temperature");
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      if (i == j) continue;
      expectClippedNormal(collect(rs, [&](const auto& r) { return r.imu.gyro_matrix(i, j); }), p.imu.gyro_cross_axis_std,
                          "gyro cross-axis");
      expectClippedNormal(collect(rs, [&](const auto& r) { return r.imu.accel_matrix(i, j); }), p.imu.accel_cross_axis_std,
                          "accel cross-axis");
    }
  // Diagonal: scale error N(0, 0.5 %) plus drift U(±5e-5/K)·ΔT, ΔT ~ N(0, 5 K), both clipped at
  // 3σ (std ×0.9866): var = σ_s² + c² σ_T² / 3.
  const double ss = 0.9866 * 0.005, st = 0.9866 * 5.0;
  const double sd = std::sqrt(ss * ss + 5e-5 * 5e-5 * st * st / 3.0);
  const Stats d = statsOf(collect(rs, [&](const auto& r) { return r.imu.accel_matrix(1, 1) - 1.0; }));
  EXPECT_NEAR(d.std, sd, 0.05 * sd);
  // Bias drift: U(±c)·ΔT, var = c² var(ΔT) / 3, bounded by c |ΔT|.
  const double sb = p.imu.gyro_bias_temp_coeff_rad_s_K * 5.0 / std::sqrt(3.0);
  const Stats b = statsOf(collect(rs, [&](const auto& r) { return r.imu.gyro_bias_rad_s(2); }));
  EXPECT_NEAR(b.std, 0.9866 * sb, 0.05 * sb);
  for (const auto& r : rs)
    EXPECT_LE(r.imu.accel_bias_m_s2.cwiseAbs().maxCoeff(),
              p.imu.accel_bias_temp_coeff_m_s2_K * std::abs(r.imu.temperature_change_K) + 1e-15);
}

TEST(VehicleRealisation, PerRotorGainCoMOffsetAndTiltActWithTheRightSigns) {
  const VehicleParams v;
  const double T = v.hoverThrustPerRotorN();
  const StateVector x = VehicleState::hover(Vec3::Zero(), T).toVector();
  const Vec4 u = Vec4::Constant(T);
  {  // Rotor 0 with 10 % more k_n: its thrust target is 10 % higher, the others unchanged.
    VehicleRealisation r = nominalRealisation(v);
    r.thrust_coeff_N_per_rpm2(0) *= 1.1;
    const RealisedPlant plant(r);
    const StateVector xd = plant.derivative(x, plant.commandGain(1.0).cwiseProduct(u), ExternalWrench{});
    EXPECT_NEAR(xd(sx::kT + 0), 0.1 * T / v.motor_time_constant_s, 1e-9);
    EXPECT_NEAR(xd(sx::kT + 1), 0.0, 1e-12);
  }
  {  // CoM 1 cm forward: equal thrusts pitch the nose down, J_y ω̇_y = −Σ(x_i − c_x) T = 4 c_x T.
    VehicleRealisation r = nominalRealisation(v);
    r.com_offset_B_m.x() = 0.01;
    const RealisedPlant plant(r);
    const StateVector xd = plant.derivative(x, u, ExternalWrench{});
    EXPECT_NEAR(xd(sx::kW + 1), 4.0 * 0.01 * T / v.inertia_kg_m2.y(), 1e-9);
    EXPECT_NEAR(xd(sx::kW + 0), 0.0, 1e-9);
  }
  {  // Every rotor axis tilted by +α about body x: the thrust gains a −y component −sin α ΣT.
    VehicleRealisation r = nominalRealisation(v);
    const double alpha = 0.02;
    for (int i = 0; i < 4; ++i) r.rotor_axis_B.col(i) = Vec3(0.0, -std::sin(alpha), std::cos(alpha));
    const RealisedPlant plant(r);
    const StateVector xd = plant.derivative(x, u, ExternalWrench{});
    EXPECT_NEAR(xd(sx::kV + 1), -std::sin(alpha) * 4.0 * T / v.mass_kg, 1e-9);
    EXPECT_NEAR(xd(sx::kV + 2), (std::cos(alpha) * 4.0 * T) / v.mass_kg - v.gravity_m_s2, 1e-9);
  }
}

TEST(VehicleRealisation, BatterySagsWithChargeAndLoad) {
  // Chen & Rincón-Mora's curve: 4.1029 V full, 3.8034 V at half charge, 2.654 V empty.
  EXPECT_NEAR(lipoOpenCircuitVoltage(1.0), 3.685 + 0.2156 - 0.1178 + 0.3201, 1e-12);
  EXPECT_NEAR(lipoOpenCircuitVoltage(0.5), 3.8034, 1e-4);
  EXPECT_NEAR(lipoOpenCircuitVoltage(0.0), 3.685 - 1.031, 1e-12);
  for (double s = 0.05; s < 1.0; s += 0.05) EXPECT_GT(lipoOpenCircuitVoltage(s + 0.05), lipoOpenCircuitVoltage(s));

  const VehicleParams v;
  const double W = v.mass_kg * v.gravity_m_s2;
  VehicleRealisation r = nominalRealisation(v);
  r.battery.enabled = true;
  r.initial_soc = 0.9;
  r.cell_resistance_ohm = 0.008;
  Battery b;
  b.reset(r, W);
  // The current delivers the hover power: n (OCV − I R) I = P.
  const double ocv = lipoOpenCircuitVoltage(0.9);
  EXPECT_NEAR(4.0 * (ocv - b.currentA() * 0.008) * b.currentA(), r.battery.hover_power_W, 1e-6);
  EXPECT_NEAR(b.cellVoltageV(), ocv - b.currentA() * 0.008, 1e-12);
  const double f_hover = b.thrustFactor();
  EXPECT_NEAR(f_hover, std::pow(b.cellVoltageV() / r.battery.reference_cell_voltage_V, 2), 1e-12);
  // Twice the thrust draws 2^1.5 the power: more sag, lower thrust per command.
  b.step(2.0 * W, 0.0);
  EXPECT_LT(b.thrustFactor(), f_hover);
  // A minute of hover discharges ∫I dt / capacity; at constant power the current rises as the
  // voltage falls, and the thrust per command falls.
  b.reset(r, W);
  const double i0 = b.currentA();
  double charge_As = 0.0;
  for (int k = 0; k < 60000; ++k) {
    b.step(W, 1e-3);
    charge_As += b.currentA() * 1e-3;
  }
  EXPECT_NEAR(b.soc(), 0.9 - charge_As / (3600.0 * r.battery.capacity_Ah), 1e-9);
  EXPECT_GT(b.currentA(), i0);
  EXPECT_GT(charge_As, i0 * 60.0);
  EXPECT_LT(b.thrustFactor(), f_hover);
}

TEST(VehicleRealisation, SimulatorSensorsSeeTheRealisedImuAndRotors) {
  const VehicleParams v;
  SimulatorParams p;
  p.sensors.imu.accel_noise_m_s2 = p.sensors.imu.gyro_noise_rad_s = 0.0;
  p.sensors.imu.accel_bias_m_s2 = p.sensors.imu.gyro_bias_rad_s = 0.0;
  p.sensors.rotor_speed.noise_rpm = p.sensors.rotor_speed.quantisation_rpm = 0.0;
  p.realisation.thrust_coeff_rel_std = 0.05;
  p.realisation.imu.accel_scale_factor_std = 0.01;
  p.realisation.imu.accel_cross_axis_std = 0.01;
  Simulator sim(v, p);
  const VehicleState s0 = VehicleState::hover(Vec3(0, 0, 1), v.hoverThrustPerRotorN());
  sim.reset(s0, 5);
  const VehicleRealisation& r = sim.realisation();
  SensorOutputs out;
  bool seen_imu = false, seen_rpm = false;
  for (int k = 0; k < 4 && !(seen_imu && seen_rpm); ++k) {
    ASSERT_EQ(sim.step(&out), Status::kOk);
    if (out.has_imu) {
      const Mat3 R = rotationFromWxyz<double>(sim.state().q_WB);
      const Vec3 f_true = R.transpose() * (sim.trueAcceleration() - Vec3(0, 0, -v.gravity_m_s2));
      EXPECT_LT((out.imu.specific_force_B - r.imu.accel_matrix * f_true).norm(), 1e-12);
      EXPECT_GT((out.imu.specific_force_B - f_true).norm(), 1e-3);
      seen_imu = true;
    }
    if (out.has_rotor_speed) {
      for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(out.rotor_speed.rpm(i), std::sqrt(sim.state().thrust_N(i) / r.thrust_coeff_N_per_rpm2(i)), 1e-6);
      seen_rpm = true;
    }
  }
  EXPECT_TRUE(seen_imu && seen_rpm);
}

TEST(VehicleRealisation, BadProfilesAreRefusedByName) {
  RealisationProfile p;
  p.mass_rel_std = -0.1;
  try {
    p.validate();
    FAIL() << "accepted a negative spread";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("mass_rel_std"), std::string::npos);
  }
  p = RealisationProfile{};
  p.battery.initial_soc_min = 0.9;
  p.battery.initial_soc_max = 0.5;
  EXPECT_THROW(p.validate(), ConfigError);
  p = RealisationProfile{};
  p.imu.temperature_change_std_K = 100.0;
  EXPECT_THROW(p.validate(), ConfigError);
}

}  // namespace
}  // namespace dapcf
