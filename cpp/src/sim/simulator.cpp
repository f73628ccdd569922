#include "dapcf/sim/simulator.hpp"

#include "dapcf/core/error.hpp"
#include "dapcf/core/quaternion.hpp"

namespace dapcf {

void SimulatorParams::validate() const {
  requireInRange("physics_rate_hz", physics_rate_hz, 10.0, 1e6);
  validateNested("sensors", [&] { sensors.validate(); });
  requireAllNonNegative("parasitic_drag_kg_m", parasitic_drag_kg_m);
  validateNested("realisation", [&] { realisation.validate(); });
}

namespace {
const SimulatorParams& validated(const SimulatorParams& p) {
  p.validate();
  return p;
}
}  // namespace

Simulator::Simulator(const VehicleParams& vehicle, const SimulatorParams& params)
    : model_(vehicle),
      params_(validated(params)),
      plant_(nominalRealisation(vehicle)),
      dt_(1.0 / params.physics_rate_hz),
      sensors_(params.sensors, model_.allocation(), 1.0 / params.physics_rate_hz) {
  reset(VehicleState::hover(Vec3::Zero(), vehicle.hoverThrustPerRotorN()), 0);
}

void Simulator::reset(const VehicleState& initial, std::uint64_t seed) {
  if (!initial.finite()) throw ConfigError("initial_state", "must be finite");
  if (std::abs(initial.q_WB.norm() - 1.0) > 1e-6) throw ConfigError("initial_state.q_WB", "must be a unit quaternion");
  state_ = initial;
  u_ = initial.thrust_N;
  t_ = 0.0;
  truth_ = TrueDisturbance{};
  truth_.t_s = 0.0;
  truth_.force_W.setZero();
  truth_.torque_B.setZero();
  truth_.delta_thrust_N.setZero();
  truth_.v_air_W.setZero();
  truth_.parasitic_drag_W.setZero();
  accel_W_.setZero();
  // The plant of this flight: drawn from the seed, so a flight replays with its own vehicle.
  plant_ = RealisedPlant(drawRealisation(model_.params(), params_.realisation, seed));
  battery_.reset(plant_.realisation(), model_.params().mass_kg * model_.params().gravity_m_s2);
  sensors_.setPlant(plant_.realisation().imu, plant_.realisation().thrust_coeff_N_per_rpm2);
  // Each effect gets its own stream derived from the seed so adding one does not shift another.
  for (std::size_t i = 0; i < effects_.size(); ++i) effects_[i]->reset(seed * 1000003ULL + 17ULL * (i + 1));
  sensors_.reset(seed);
}

void Simulator::addEffect(std::shared_ptr<ExternalEffect> effect) {
  if (!effect) throw ConfigError("effect", "must not be null");
  effects_.push_back(std::move(effect));
}

void Simulator::clearEffects() { effects_.clear(); }

Status Simulator::setRotorCommand(const Vec4& thrust_N) noexcept {
  if (!thrust_N.allFinite()) return Status::kInvalidInput;
  const auto& p = model_.params();
  const Vec4 clamped = thrust_N.cwiseMax(p.rotor_thrust_min_N).cwiseMin(p.rotor_thrust_max_N);
  u_ = clamped;
  return clamped == thrust_N ? Status::kOk : Status::kSaturated;
}

Status Simulator::step(SensorOutputs* sensors) noexcept {
  EffectOutput e;
  for (auto& effect : effects_) e.add(effect->evaluate(t_, state_, dt_));

  // Total external wrench of eqs. (1), (3): per-rotor ΔT through M_t, the effects' own force
  // and torque, the change of rotor drag from wind and blockage over the nominal term, and the
  // parasitic drag (at the centre of mass: no torque). Both drags see the summed air velocity.
  const Mat3 R = rotationFromWxyz<double>(state_.q_WB);
  const Mat3 D = R * plant_.body().params().rotor_drag_kg_s.asDiagonal() * R.transpose();
  const Vec3 v_rel_W = state_.v_W - e.v_air_W;
  const Vec3 v_rel_B = R.transpose() * v_rel_W;
  const Vec3 parasitic = -e.drag_gain * v_rel_B.norm() * (R * params_.parasitic_drag_kg_m.cwiseProduct(v_rel_B));
  ExternalWrench w;
  w.f_ext_W = R.col(2) * e.delta_thrust_N.sum() + e.force_W + parasitic -
              D * (e.drag_gain * v_rel_W - state_.v_W);
  w.tau_ext_B = model_.allocation().torqueMatrix() * e.delta_thrust_N + e.torque_B;

  // The rotors turn the held commands into thrust with the plant's own gains and the battery's
  // voltage of the last step (the pack changes slowly against one physics step).
  const Vec4 u_eff = plant_.commandGain(battery_.thrustFactor()).cwiseProduct(u_);
  const StateVector x = state_.toVector();
  const StateVector xn = plant_.rk4Step(x, u_eff, w, dt_);
  if (!xn.allFinite()) return Status::kInvalidInput;
  state_ = VehicleState::fromVector(xn);
  t_ += dt_;
  battery_.step(state_.thrust_N.sum(), dt_);

  truth_.t_s = t_;
  truth_.force_W = w.f_ext_W;
  truth_.torque_B = w.tau_ext_B;
  truth_.delta_thrust_N = e.delta_thrust_N;
  truth_.v_air_W = e.v_air_W;
  truth_.parasitic_drag_W = parasitic;
  const StateVector xd = plant_.derivative(xn, u_eff, w);
  accel_W_ = xd.segment<3>(sx::kV);

  if (sensors != nullptr) {
    if (params_.sensors_enabled) {
      // The IMU sits at the nominal centre, −c_B from the true centre of mass: it also feels
      // ω̇ × r + ω × (ω × r).
      const Vec3 r_B = -plant_.realisation().com_offset_B_m;
      const Vec3 w_B = state_.w_B;
      const Vec3 lever_B = xd.segment<3>(sx::kW).cross(r_B) + w_B.cross(w_B.cross(r_B));
      const Vec3 accel_imu_W = accel_W_ + rotationFromWxyz<double>(state_.q_WB) * lever_B;
      sensors_.sample(t_, state_, accel_imu_W, Vec3(0.0, 0.0, -model_.params().gravity_m_s2), sensors);
    } else {
      sensors->has_imu = sensors->has_rotor_speed = sensors->has_odometry = false;
    }
  }
  return Status::kOk;
}

}  // namespace dapcf
