#pragma once
// Near-wall aerodynamics and wind (shared/AERO.md, docs/aerodynamics.md): per-rotor ground,
// ceiling and wall thrust factors from per-rotor surface distances, wall suction, confinement-
// and speed-dependent recirculation turbulence (seeded Ornstein–Uhlenbeck processes), horizontal
// buffeting, blockage-corrected rotor drag and wind (constant, OU gusts, fan jets).
//
// Output convention (sim/external_effect.hpp): delta_thrust_N holds ΔT_i = T_i^eff − T_i, which
// the simulator applies through M_t (so the collective R[0,0,ΣΔT], the torques r_i × ΔT_i e3 and
// the yaw terms s_i k_t ΔT_i are NOT repeated here); force_W = Σ F_w,i + F_h (wall suction and
// buffeting, world frame, N); torque_B = Σ r_i × Rᵀ F_w,i + r_rotor × Rᵀ F_h (body frame, N·m);
// drag_gain = 1/(1 − β)²; v_air_W the air velocity seen by the rotor drag (m/s).
//
// Rotor geometry comes from the vehicle: R = propeller_radius_m, rotor positions r_i, the
// adjacent-rotor spacing d = 2a and the diagonal spacing b = 2√2 a from M_t (DESIGN §2).
// κ_g, K1 and σ_0 are fitted to the paper's three hover numbers, not validated.
#include <cstdint>
#include <memory>
#include <random>

#include "dapcf/core/status.hpp"
#include "dapcf/model/allocation.hpp"
#include "dapcf/model/messages.hpp"
#include "dapcf/model/vehicle_params.hpp"
#include "dapcf/sim/external_effect.hpp"
#include "dapcf/sim/world.hpp"

namespace dapcf {

struct WindParams {
  Vec3 constant_m_s = Vec3::Zero();   // steady wind, world frame
  double gust_std_m_s = 0.0;          // OU gust standard deviation per axis
  double gust_time_constant_s = 1.0;  // OU correlation time of the gusts
  double fan_turbulence = 0.15;       // OU fluctuation of a fan jet relative to its local speed
  bool fans_enabled = true;           // add the world's fan jets
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("constant_m_s", &WindParams::constant_m_s, "steady wind, world frame");
    v.field("gust_std_m_s", &WindParams::gust_std_m_s, "OU gust standard deviation per axis");
    v.field("gust_time_constant_s", &WindParams::gust_time_constant_s, "OU correlation time of the gusts");
    v.field("fan_turbulence", &WindParams::fan_turbulence, "OU fluctuation of a fan jet relative to its local speed");
    v.field("fans_enabled", &WindParams::fans_enabled, "add the world's fan jets");
  }
  void validate() const;
};

struct AeroParams {
  // Ground effect, multirotor form (Sanchez-Cuevas, Heredia, Ollero 2017).
  double ground_gain = 2.66;            // κ_g (fitted: 1.4 N at 0.2 m)
  double body_coeff = 2.0;              // K_b
  double induced_velocity_m_s = 9.1;    // v_i, hover induced velocity (forward-flight factor)
  // Ceiling effect (Sanchez-Cuevas et al. 2017, 2019).
  double ceiling_k1 = 1.17;             // K1 (fitted: 1.3 N at 1.0 m, ceiling at 1.2 m)
  double ceiling_k2_m = 0.0;            // K2
  // Walls.
  double wall_suction = 0.05;           // c_w0: suction per rotor thrust at one radius
  double wall_range_radii = 4.0;        // x_max: no suction beyond x_max R
  double wall_thrust_loss = 0.04;       // k_wT
  double wall_loss_decay = 1.0;         // λ_w (in radii)
  double factor_max = 1.6;              // clip of each thrust factor
  double min_distance_radii = 0.5;      // distances clipped to ≥ this many radii
  // Recirculation turbulence.
  bool turbulence_enabled = true;
  double turbulence_sigma0 = 0.159;     // σ_0 (fitted: mean |F_z| 0.5 N at 0.6 m)
  double confinement_ref = 0.256;       // Γ_ref (0.6 × 0.6 m tunnel)
  double confinement_exp = 0.5;         // p
  double confinement_range_m = 1.5;     // L: farther surfaces do not close the recirculation
  double surface_boost = 1.0;           // a_n
  double surface_decay_m = 0.15;        // λ_n
  double rotor_correlation = 0.5;       // ρ
  double buffet_lateral = 0.6;          // r_lat
  double buffet_longitudinal = 0.3;     // r_long
  double speed_ref_m_s = 0.577;         // v_c
  double speed_exp = 1.47;              // p_v
  double correlation_length_m = 0.3;    // L_c
  double recirculation_speed_m_s = 2.0; // u_r
  // Drag.
  double frontal_area_m2 = 0.03;        // A_front
  double blockage_max = 0.8;            // β clip
  double surface_range_m = 3.0;         // box faces farther than this are ignored
  WindParams wind;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("ground_gain", &AeroParams::ground_gain, "κ_g (fitted: 1.4 N at 0.2 m)");
    v.field("body_coeff", &AeroParams::body_coeff, "K_b");
    v.field("induced_velocity_m_s", &AeroParams::induced_velocity_m_s, "v_i, hover induced velocity (forward-flight factor)");
    v.field("ceiling_k1", &AeroParams::ceiling_k1, "K1 (fitted: 1.3 N at 1.0 m, ceiling at 1.2 m)");
    v.field("ceiling_k2_m", &AeroParams::ceiling_k2_m, "K2");
    v.field("wall_suction", &AeroParams::wall_suction, "c_w0: suction per rotor thrust at one radius");
    v.field("wall_range_radii", &AeroParams::wall_range_radii, "x_max: no suction beyond x_max R");
    v.field("wall_thrust_loss", &AeroParams::wall_thrust_loss, "k_wT");
    v.field("wall_loss_decay", &AeroParams::wall_loss_decay, "λ_w (in radii)");
    v.field("factor_max", &AeroParams::factor_max, "clip of each thrust factor");
    v.field("min_distance_radii", &AeroParams::min_distance_radii, "distances clipped to ≥ this many radii");
    v.field("turbulence_enabled", &AeroParams::turbulence_enabled, "Recirculation turbulence.");
    v.field("turbulence_sigma0", &AeroParams::turbulence_sigma0, "σ_0 (fitted: mean |F_z| 0.5 N at 0.6 m)");
    v.field("confinement_ref", &AeroParams::confinement_ref, "Γ_ref (0.6 × 0.6 m tunnel)");
    v.field("confinement_exp", &AeroParams::confinement_exp, "p");
    v.field("confinement_range_m", &AeroParams::confinement_range_m, "L: farther surfaces do not close the recirculation");
    v.field("surface_boost", &AeroParams::surface_boost, "a_n");
    v.field("surface_decay_m", &AeroParams::surface_decay_m, "λ_n");
    v.field("rotor_correlation", &AeroParams::rotor_correlation, "ρ");
    v.field("buffet_lateral", &AeroParams::buffet_lateral, "r_lat");
    v.field("buffet_longitudinal", &AeroParams::buffet_longitudinal, "r_long");
    v.field("speed_ref_m_s", &AeroParams::speed_ref_m_s, "v_c");
    v.field("speed_exp", &AeroParams::speed_exp, "p_v");
    v.field("correlation_length_m", &AeroParams::correlation_length_m, "L_c");
    v.field("recirculation_speed_m_s", &AeroParams::recirculation_speed_m_s, "u_r");
    v.field("frontal_area_m2", &AeroParams::frontal_area_m2, "A_front");
    v.field("blockage_max", &AeroParams::blockage_max, "β clip");
    v.field("surface_range_m", &AeroParams::surface_range_m, "box faces farther than this are ignored");
    v.field("wind", &AeroParams::wind, "constant wind, gusts and the fans' jets");
  }
  void validate() const;
};

// What the last evaluation computed (for plots and tests).
struct AeroDetails {
  Vec4 eta_ground = Vec4::Ones(), eta_ceiling = Vec4::Ones(), eta_wall = Vec4::Ones();
  Vec4 floor_distance_m = Vec4::Constant(kNaN), ceiling_distance_m = Vec4::Constant(kNaN);
  Vec4 sigma_rel = Vec4::Zero();     // σ_i
  Vec4 epsilon = Vec4::Zero();       // ε_i
  double confinement = kNaN;         // Γ
  double speed_factor = kNaN;        // S(|v|)
  double tau_c_s = kNaN;             // turbulence correlation time
  double blockage = kNaN;            // β
  double sigma_fz_N = kNaN;          // σ_Fz, vertical force spread
  Vec3 wall_force_W = Vec3::Zero();  // Σ F_w,i
  Vec3 buffet_force_W = Vec3::Zero();
  CrossSectionDistances cross_section;
};

class AerodynamicEffect final : public ExternalEffect {
 public:
  AerodynamicEffect(std::shared_ptr<const World> world, const VehicleParams& vehicle, const AeroParams& params);

  void reset(std::uint64_t seed) override;
  EffectOutput evaluate(double t_s, const VehicleState& state, double dt_s) noexcept override;
  // The deterministic part (turbulence and gusts at zero) without touching the random state.
  EffectOutput evaluateSteady(const VehicleState& state, AeroDetails* details) const noexcept;

  // Total external wrench of an output as the simulator's ground truth defines it: ΔT_i through
  // M_t added to force_W / torque_B (TrueDisturbance of sim/simulator.hpp).
  ExternalWrench totalWrench(const EffectOutput& out, const VehicleState& state) const noexcept;

  const AeroDetails& lastDetails() const { return details_; }
  Status lastStatus() const { return status_; }
  const AeroParams& params() const { return p_; }
  const World& world() const { return *world_; }
  std::shared_ptr<const World> worldPtr() const { return world_; }

 private:
  struct Noise {
    double u0 = 0.0;
    Vec4 u = Vec4::Zero();
    Vec2 ub = Vec2::Zero();
    Vec3 gust = Vec3::Zero();
  };
  EffectOutput compute(const VehicleState& s, const Noise& nz, AeroDetails* d) const noexcept;
  struct RotorNearWall {
    double floor_m = kNaN, ceiling_m = kNaN;  // along −n / +n to the nearest up- / down-facing surface
    double eta_ground = 1.0, eta_ceiling = 1.0, eta_wall = 1.0;
    double near = 0.0;                        // Σ exp(−d / surface_decay) over the surfaces
    Vec3 suction_W = Vec3::Zero();            // side walls' pull on this rotor
  };
  RotorNearWall rotorNearWall(const Vec3& p_i, const Vec3& n, double thrust_N, double ff, LocalSurfaces* ls) const noexcept;
  double normal() noexcept { return normal_(rng_); }

  std::shared_ptr<const World> world_;
  VehicleParams vehicle_;
  AeroParams p_;
  Allocation alloc_;
  double R_, d_, b_, a_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Noise noise_;
  AeroDetails details_;
  Status status_ = Status::kOk;
};

}  // namespace dapcf
