#include "dapcf/planning/disturbance_aware_planner.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

const char* toString(PlannerEvent e) {
  switch (e) {
    case PlannerEvent::kNone: return "none";
    case PlannerEvent::kPlanned: return "planned";
    case PlannerEvent::kRetimed: return "retimed";
    case PlannerEvent::kReplanned: return "replanned";
    case PlannerEvent::kKeptLast: return "kept_last";
    case PlannerEvent::kStopAndHover: return "stop_and_hover";
  }
  return "unknown";
}

void PlannerParams::validate() const {
  try {
    astar.validate();
  } catch (const ConfigError& e) {
    throw ConfigError("astar." + e.field(), e.what());
  }
  try {
    ompl.validate();
  } catch (const ConfigError& e) {
    throw ConfigError("ompl." + e.field(), e.what());
  }
  try {
    minco.validate();
  } catch (const ConfigError& e) {
    throw ConfigError("minco." + e.field(), e.what());
  }
  try {
    certifier.validate();
  } catch (const ConfigError& e) {
    throw ConfigError("certifier." + e.field(), e.what());
  }
  requireNonNegative("retime_threshold_m_s", retime_threshold_m_s);
  requireInRange("initial_speed_fraction", initial_speed_fraction, 0.1, 1.0);
  requirePositive("min_piece_duration_s", min_piece_duration_s);
  if (max_attempts < 1 || max_attempts > 10) throw ConfigError("max_attempts", "must be in [1, 10]");
  requirePositive("goal_tolerance_m", goal_tolerance_m);
  if (!(extend_partial_within_s > 0.0))  // +inf allowed: extend on every map change
    throw ConfigError("extend_partial_within_s", "must be > 0 (inf: on every map change), got " +
                                                      detail::str(extend_partial_within_s));
  const double need = certifier.collision_radius_m + certifier.clearance_margin_m;
  if (minco.safety_margin_m < need)
    throw ConfigError("minco.safety_margin_m", "must be >= the certified clearance " + detail::str(need) +
                                                   " m (collision radius + margin), got " +
                                                   detail::str(minco.safety_margin_m));
}

DisturbanceAwarePlanner::DisturbanceAwarePlanner(const PlannerParams& params) { reset(params); }
DisturbanceAwarePlanner::~DisturbanceAwarePlanner() = default;

void DisturbanceAwarePlanner::reset(const PlannerParams& params) {
  params.validate();
  params_ = params;
  astar_.reset(params.astar);
  if (params.front_end == FrontEndKind::kOmpl)
    ompl_ = std::make_unique<OmplFrontEnd>(params.ompl);
  else
    ompl_.reset();
  minco_.reset(params.minco);
  certifier_.reset(params.certifier);
  traj_ = PolynomialTrajectory();
  goal_ = nanVec3();
  v_plan_ = kNaN;
  reaches_goal_ = false;
  map_grew_ = false;
  stop_ = false;
}

std::vector<Vec3> DisturbanceAwarePlanner::viaPoints() const {
  std::vector<Vec3> w;
  double t = traj_.startTime();
  for (int g = 0; g + 1 < traj_.numPieces(); ++g) {
    t += traj_.pieces()[g].duration_s;
    w.push_back(traj_.sample(t).p);
  }
  return w;
}

KinematicLimits DisturbanceAwarePlanner::limitsFor(const BoundaryState& start, double v_max) const {
  KinematicLimits lim;
  lim.a_max_m_s2 = params_.minco.a_max_m_s2;
  lim.j_max_m_s3 = params_.minco.j_max_m_s3;
  const double v0 = start.v_W.norm();
  if (v0 > v_max) {
    // Decelerate to the new limit at half the acceleration limit instead of demanding it at
    // once, after a short hold that leaves the jerk-limited acceleration time to turn around.
    const double hold = 0.25;
    lim.v_max.t_s = {0.0, hold, hold + (v0 - v_max) / (0.5 * lim.a_max_m_s2)};
    lim.v_max.v_m_s = {1.02 * v0, 1.02 * v0, v_max};
  } else {
    lim.v_max = SpeedLimitProfile::constant(v_max);
  }
  return lim;
}

Status DisturbanceAwarePlanner::backEnd(double t_s, const BoundaryState& start, std::vector<Vec3> points,
                                        const Eigen::VectorXd* T0_in, double v_max, const ObstacleMap& map,
                                        PlannerOutput* out, PolynomialTrajectory* result) {
  // points: via-points followed by the end point (the start is `start`).
  const KinematicLimits lim = limitsFor(start, v_max);
  BoundaryState tail;
  tail.p_W = points.back();
  tail.v_W.setZero();
  tail.a_W.setZero();
  const Vec3 heading = points.back() - start.p_W;
  const double yaw = std::hypot(heading.x(), heading.y()) > 1e-6 ? std::atan2(heading.y(), heading.x()) : 0.0;
  Eigen::VectorXd T0_warm;
  if (T0_in) T0_warm = *T0_in;
  Status last = Status::kSolverFailed;
  for (int attempt = 0; attempt < params_.max_attempts; ++attempt) {
    out->attempts = attempt + 1;
    // Attempt 1: as given; attempt 2: same pieces (topology and warm start kept), stiffer
    // penalties; attempt 3+: more freedom as well.
    if (attempt > 1 && points.size() < 64) {
      // Split every segment in two; the warm-start durations no longer apply.
      std::vector<Vec3> finer;
      Vec3 prev = start.p_W;
      for (const Vec3& p : points) {
        finer.push_back(0.5 * (prev + p));
        finer.push_back(p);
        prev = p;
      }
      points.swap(finer);
      T0_warm.resize(0);
    }
    const int m = static_cast<int>(points.size());
    Eigen::Matrix3Xd W(3, m - 1);
    for (int i = 0; i < m - 1; ++i) W.col(i) = points[i];
    Eigen::VectorXd T0(m);
    if (T0_warm.size() == m) {
      T0 = T0_warm;
    } else {
      Vec3 prev = start.p_W;
      for (int i = 0; i < m; ++i) {
        const double len = (points[i] - prev).norm();
        T0(i) = std::max(params_.min_piece_duration_s, len / (params_.initial_speed_fraction * v_max));
        prev = points[i];
      }
      // Time to accelerate from the start state and to stop at the end.
      const double ramp = v_max / params_.minco.a_max_m_s2;
      T0(0) += ramp;
      T0(m - 1) += ramp;
    }
    MincoParams mp = params_.minco;
    mp.weight_collision *= std::pow(4.0, attempt);
    mp.weight_dynamics *= std::pow(4.0, attempt);
    minco_.reset(mp);
    PolynomialTrajectory cand;
    last = minco_.optimize(start, tail, W, T0, &map, lim.v_max, t_s, yaw, &cand, &out->minco);
    out->pieces = m;
    if (last != Status::kOk) {
      out->failed_stage = "MINCO";
      continue;
    }
    last = certifier_.certify(cand, map, lim, &out->certificate);
    if (last != Status::kOk) out->failed_stage = toString(out->certificate.failure);
    if (last == Status::kOk) {
      *result = std::move(cand);
      out->failed_stage = "";
      minco_.reset(params_.minco);
      traj_limits_ = lim;
      return Status::kOk;
    }
  }
  minco_.reset(params_.minco);
  return last == Status::kOk ? Status::kSolverFailed : last;
}

Status DisturbanceAwarePlanner::replan(double t_s, const BoundaryState& start, double v_max, const ObstacleMap& map,
                                       PlannerOutput* out, PlannerEvent success_event) {
  PathFrontEnd* fe = ompl_ ? static_cast<PathFrontEnd*>(ompl_.get()) : static_cast<PathFrontEnd*>(&astar_);
  map_grew_ = false;  // this attempt sees the whole map (a failed one waits for the map to grow)
  Status st = fe->search(map, start.p_W, goal_, &out->front_end);
  if (st != Status::kOk || out->front_end.waypoints.size() < 2) {
    out->failed_stage = "front end";
    return st == Status::kOk ? Status::kInfeasible : st;
  }
  std::vector<Vec3> pts(out->front_end.waypoints.begin() + 1, out->front_end.waypoints.end());
  PolynomialTrajectory result;
  st = backEnd(t_s, start, pts, nullptr, v_max, map, out, &result);
  if (st != Status::kOk) return st;
  traj_ = std::move(result);
  v_plan_ = v_max;
  reaches_goal_ = out->front_end.reached_goal;
  stop_ = false;
  out->event = success_event;
  out->reaches_goal = reaches_goal_;
  return Status::kOk;
}

Status DisturbanceAwarePlanner::retime(double t_s, const BoundaryState& start, double v_max, const ObstacleMap& map,
                                       PlannerOutput* out) {
  // Remaining via-points of the current trajectory (junctions later than t + min duration).
  std::vector<Vec3> pts;
  std::vector<double> durs;
  double t = traj_.startTime();
  double prev = t_s;
  const double scale = v_plan_ / v_max;
  for (int g = 0; g < traj_.numPieces(); ++g) {
    t += traj_.pieces()[g].duration_s;
    const bool last = g + 1 == traj_.numPieces();
    if (!last && t <= t_s + params_.min_piece_duration_s) continue;
    pts.push_back(last ? traj_.sample(traj_.endTime()).p : traj_.sample(t).p);
    durs.push_back(std::max(params_.min_piece_duration_s, (t - prev) * scale));
    prev = t;
  }
  Eigen::VectorXd T0 = Eigen::Map<Eigen::VectorXd>(durs.data(), static_cast<Eigen::Index>(durs.size()));
  PolynomialTrajectory result;
  const Status st = backEnd(t_s, start, pts, &T0, v_max, map, out, &result);
  if (st != Status::kOk) return st;
  traj_ = std::move(result);
  v_plan_ = v_max;
  stop_ = false;
  out->event = PlannerEvent::kRetimed;
  out->reaches_goal = reaches_goal_;
  return Status::kOk;
}

Status DisturbanceAwarePlanner::fallback(double t_s, const ObstacleMap& map, PlannerOutput* out) {
  if (!traj_.empty()) {
    CertificateReport rep;
    if (certifier_.certify(traj_, map, traj_limits_, &rep, t_s, false) == Status::kOk) {
      out->event = PlannerEvent::kKeptLast;
      out->status = Status::kFallback;
      out->pieces = traj_.numPieces();
      out->reaches_goal = reaches_goal_;
      return out->status;
    }
  }
  stop_ = true;
  out->event = PlannerEvent::kStopAndHover;
  out->status = Status::kInfeasible;
  return out->status;
}

Status DisturbanceAwarePlanner::plan(double t_s, const BoundaryState& start, const Vec3& goal_W, double v_max_m_s,
                                     const ObstacleMap& map, PlannerOutput* out) {
  *out = PlannerOutput();
  out->t_s = t_s;
  if (!std::isfinite(t_s) || !start.finite() || !goal_W.allFinite() || !std::isfinite(v_max_m_s) || !(v_max_m_s > 0.0)) {
    out->status = Status::kInvalidInput;
    return out->status;
  }
  goal_ = goal_W;
  const Status st = replan(t_s, start, v_max_m_s, map, out, PlannerEvent::kPlanned);
  if (st == Status::kOk) {
    out->status = Status::kOk;
    return out->status;
  }
  return fallback(t_s, map, out);
}

Status DisturbanceAwarePlanner::step(double t_s, const BoundaryState& current, double v_max_m_s, bool map_changed,
                                     const ObstacleMap& map, PlannerOutput* out) {
  *out = PlannerOutput();
  out->t_s = t_s;
  if (!std::isfinite(t_s) || !current.finite() || !std::isfinite(v_max_m_s) || !(v_max_m_s > 0.0)) {
    out->status = Status::kInvalidInput;
    return out->status;
  }
  if (traj_.empty() || !goal_.allFinite()) {
    out->status = Status::kNotReady;
    return out->status;
  }
  out->pieces = traj_.numPieces();
  out->reaches_goal = reaches_goal_;
  const bool finished = t_s >= traj_.endTime();
  const bool at_goal = (current.p_W - goal_).norm() < params_.goal_tolerance_m;
  if (at_goal && finished) {
    out->status = Status::kOk;
    return out->status;
  }
  bool need_replan = false;
  if (map_changed) {
    map_grew_ = true;
    CertificateReport rep;
    const Status cs = certifier_.certify(traj_, map, traj_limits_, &rep, t_s, false);
    out->certificate = rep;
    need_replan = cs != Status::kOk;  // collision risk or a blocked path
  }
  if (!reaches_goal_ && map_grew_ && traj_.endTime() - t_s < params_.extend_partial_within_s) need_replan = true;
  if (stop_) need_replan = true;  // keep trying to find a way out of stop-and-hover
  if (finished && !at_goal) need_replan = true;
  const bool speed_changed = std::abs(v_max_m_s - v_plan_) > params_.retime_threshold_m_s;
  Status st = Status::kOk;
  if (need_replan) {
    st = replan(t_s, current, v_max_m_s, map, out, PlannerEvent::kReplanned);
  } else if (speed_changed && !finished) {
    st = retime(t_s, current, v_max_m_s, map, out);
  } else {
    out->event = PlannerEvent::kNone;
    out->status = Status::kOk;
    return out->status;
  }
  if (st == Status::kOk) {
    out->status = Status::kOk;
    out->pieces = traj_.numPieces();
    return out->status;
  }
  return fallback(t_s, map, out);
}

}  // namespace dapcf
