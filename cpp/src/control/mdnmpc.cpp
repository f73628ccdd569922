#include "dapcf/control/mdnmpc.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

void MdnmpcParams::validate() const {
  mpc.validate();
  const auto names = mpcSolverNames();
  if (std::find(names.begin(), names.end(), solver) == names.end())
    throw ConfigError("solver", "unknown MPC back end '" + solver + "' (choose rti or ipopt)");
  requireInRange("rate_lookahead_s", rate_lookahead_s, 0.0, mpc.dt_s);
}

Mdnmpc::Mdnmpc(const VehicleParams& vehicle, const MdnmpcParams& params)
    : params_(params), vehicle_(vehicle), flatness_(vehicle) {
  params_.validate();
  vehicle_.validate();
  solver_ = makeMpcSolver(params_.solver, params_.mpc, vehicle_);
  const int N = params_.mpc.horizon_steps;
  ref_.resize(N);
  solution_.resize(N);
  good_x_.resize(static_cast<std::size_t>(N) + 1);
  shift_x_.resize(static_cast<std::size_t>(N) + 1);
  good_u_.resize(static_cast<std::size_t>(N));
  shift_u_.resize(static_cast<std::size_t>(N));
  reset();
}

void Mdnmpc::reset() {
  solver_->reset();
  have_good_ = false;
  good_t_ = kNaN;
  fallback_steps_ = 0;
  last_tangent_W_.setZero();
}

namespace {
// Below this horizontal reference speed a node has no direction of travel of its own (m/s).
constexpr double kMinTangentSpeedMS = 0.02;

Vec3 horizontalTangent(const Vec3& v_W) {
  const Vec3 h(v_W.x(), v_W.y(), 0.0);
  const double n = h.norm();
  return n >= kMinTangentSpeedMS ? Vec3(h / n) : Vec3::Zero();
}

// The horizontal normal of a horizontal unit tangent (zero for zero).
Vec3 crossOf(const Vec3& tangent) { return Vec3(-tangent.y(), tangent.x(), 0.0); }

// Each node's cross-track direction from the nodes' own tangents (see buildReference), in
// place: the real-time step allocates nothing.
void assignCrossTrack(MpcReference* ref, const Vec3& fallback_tangent) {
  auto& st = ref->states;
  // Backward: a node's own tangent, else the nearest later moving node's (zero: none).
  Vec3 later = Vec3::Zero();
  for (auto it = st.rbegin(); it != st.rend(); ++it) {
    const Vec3 t = horizontalTangent(it->v_W);
    if (t.squaredNorm() > 0.0) later = t;
    it->cross_track_W = later;
  }
  // Forward: the nodes after the last moving one take it (or the last direction flown).
  Vec3 earlier = fallback_tangent;
  for (ReferenceState& r : st) {
    if (r.cross_track_W.squaredNorm() > 0.0)
      earlier = r.cross_track_W;
    else
      r.cross_track_W = earlier;
    r.cross_track_W = crossOf(r.cross_track_W);
  }
}
}  // namespace

bool Mdnmpc::buildReference(double t, const PolynomialTrajectory& trajectory, const Vec3& f_ext_W, MpcReference* ref,
                            const Vec3& tangent_W) const noexcept {
  const int N = params_.mpc.horizon_steps;
  const double dt = params_.mpc.dt_s;
  const InputVector lo = InputVector::Constant(vehicle_.rotor_thrust_min_N);
  const InputVector hi = InputVector::Constant(vehicle_.rotor_thrust_max_N);
  const double hover = std::clamp(vehicle_.hoverThrustPerRotorN(), vehicle_.rotor_thrust_min_N, vehicle_.rotor_thrust_max_N);
  for (int k = 0; k <= N; ++k) {
    const FlatOutput flat = trajectory.sample(t + k * dt);
    if (!(flat.p.allFinite() && flat.v.allFinite() && flat.a.allFinite() && flat.j.allFinite() &&
          flat.s.allFinite() && std::isfinite(flat.yaw)))
      return false;
    ReferenceState& r = ref->states[k];
    if (!flatness_.compute(flat, &r, f_ext_W) || !r.q_WB.allFinite() || !r.w_B.allFinite() || !r.thrust_N.allFinite()) {
      // Commanded free fall has no thrust direction: keep the path, level the attitude.
      r.t_s = flat.t_s;
      r.p_W = flat.p;
      r.v_W = flat.v;
      r.q_WB = quatFromRotationVector(Vec3(0.0, 0.0, flat.yaw));
      r.w_B.setZero();
      r.w_dot_B.setZero();
      r.thrust_N.setConstant(hover);
      r.collective_thrust_N = 4.0 * hover;
    }
    if (k < N) ref->inputs[k] = r.thrust_N.cwiseMax(lo).cwiseMin(hi);
  }
  assignCrossTrack(ref, horizontalTangent(tangent_W));
  return true;
}

void Mdnmpc::safeOutput(double t, MdnmpcOutput* out) const noexcept {
  const double hover = std::clamp(vehicle_.hoverThrustPerRotorN(), vehicle_.rotor_thrust_min_N, vehicle_.rotor_thrust_max_N);
  out->t_s = t;
  out->thrust_N.setConstant(hover);
  out->rate.t_s = t;
  out->rate.collective_thrust_N = 4.0 * hover;
  out->rate.w_des_B.setZero();
  out->rate.w_dot_des_B.setZero();
  out->rate.thrust_ff_N = out->thrust_N;
}

void Mdnmpc::commandFrom(double t, const StateVector& x0, const InputVector& u0_in, const ExternalWrench& w,
                         MdnmpcOutput* out) const noexcept {
  const InputVector u0 = u0_in.cwiseMax(InputVector::Constant(vehicle_.rotor_thrust_min_N))
                             .cwiseMin(InputVector::Constant(vehicle_.rotor_thrust_max_N));
  out->t_s = t;
  out->thrust_N = u0;
  out->rate.t_s = t;
  out->rate.collective_thrust_N = u0.sum();
  out->rate.thrust_ff_N = u0;
  // The NMPC's own prediction over its first interval (u_0 held), read at the inner loop's
  // next instants: one short RK4 step from x̂.
  const QuadrotorModel& model = solver_->problem().model();
  const double h = params_.rate_lookahead_s;
  const StateVector xl = h > 0.0 ? model.rk4Step(x0, u0, w, h) : x0;
  out->rate.w_des_B = xl.segment<3>(sx::kW);
  // ω̇_d is the angular acceleration the commanded thrusts u_0 produce. The INDI loop commands
  // the rotors directly and closes the motor lag itself (its increment uses the filtered rotor
  // thrusts), so feeding it the model's ω̇ at the *current* rotor thrusts would hide the NMPC's
  // torque command behind the 35 ms motor lag and let the attitude drift.
  StateVector xu = xl;
  xu.segment<4>(sx::kT) = u0;
  out->rate.w_dot_des_B = model.derivative(xu, u0, w).segment<3>(sx::kW);
  if (!(out->rate.w_des_B.allFinite() && out->rate.w_dot_des_B.allFinite())) {
    out->rate.w_des_B = x0.segment<3>(sx::kW).allFinite() ? Vec3(x0.segment<3>(sx::kW)) : Vec3::Zero();
    out->rate.w_dot_des_B.setZero();
  }
}

Status Mdnmpc::step(double t, const MdnmpcInput& in, MdnmpcOutput* out) noexcept {
  out->solver_status = Status::kNotReady;
  out->iterations = 0;
  out->qp_iterations = 0;
  out->cost = kNaN;
  out->solve_time_ms = out->preparation_time_ms = out->feedback_time_ms = kNaN;
  out->fallback_steps = fallback_steps_;
  const StateVector x0 = in.state.toVector();
  const double qn = x0.segment<4>(sx::kQ).norm();
  if (!std::isfinite(t) || !x0.allFinite() || std::abs(qn - 1.0) > 0.1) {
    safeOutput(t, out);
    return Status::kInvalidInput;
  }
  ExternalWrench w;
  if (params_.use_disturbance_estimate) {
    if (!in.disturbance.f_ext_W.allFinite() || (params_.use_torque_estimate && !in.disturbance.tau_ext_B.allFinite())) {
      safeOutput(t, out);
      return Status::kInvalidInput;
    }
    w.f_ext_W = in.disturbance.f_ext_W;
    if (params_.use_torque_estimate) w.tau_ext_B = in.disturbance.tau_ext_B;
  }
  if (in.trajectory == nullptr || in.trajectory->empty()) {
    safeOutput(t, out);
    return Status::kNotReady;
  }
  if (!buildReference(t, *in.trajectory, w.f_ext_W, &ref_, last_tangent_W_)) {
    safeOutput(t, out);
    return Status::kInvalidInput;
  }
  const Vec3& n0 = ref_.states.front().cross_track_W;
  if (n0.squaredNorm() > 0.0) last_tangent_W_ = Vec3(n0.y(), -n0.x(), 0.0);

  Status s = solver_->solve(t, x0, ref_, w, &solution_);
  if (forced_failure_) s = Status::kSolverFailed;  // fault injection: the solve is discarded
  out->solver_status = s;
  out->iterations = solution_.iterations;
  out->qp_iterations = solution_.qp_iterations;
  out->solve_time_ms = solution_.solve_time_ms;
  out->preparation_time_ms = solution_.preparation_time_ms;
  out->feedback_time_ms = solution_.feedback_time_ms;
  bool usable = (s == Status::kOk || s == Status::kSaturated);
  if (usable) {
    for (const auto& u : solution_.u)
      if (!u.allFinite()) usable = false;
  }
  if (usable) {
    std::copy(solution_.x.begin(), solution_.x.end(), good_x_.begin());
    std::copy(solution_.u.begin(), solution_.u.end(), good_u_.begin());
    good_t_ = t;
    have_good_ = true;
    fallback_steps_ = 0;
    out->fallback_steps = 0;
    out->cost = solution_.cost;
    commandFrom(t, x0, solution_.u[0], w, out);
    return Status::kOk;
  }
  // Fallback: the last good plan, shifted to now, for a bounded number of samples.
  if (have_good_ && fallback_steps_ < params_.mpc.fallback_max_steps &&
      mpc_detail::shiftSolution(solver_->problem(), w, good_t_, good_x_, good_u_, t, &shift_x_, &shift_u_)) {
    ++fallback_steps_;
    out->fallback_steps = fallback_steps_;
    commandFrom(t, x0, shift_u_[0], w, out);
    return Status::kFallback;
  }
  safeOutput(t, out);
  return Status::kSolverFailed;
}

}  // namespace dapcf
