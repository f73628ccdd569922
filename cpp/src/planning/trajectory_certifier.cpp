#include "dapcf/planning/trajectory_certifier.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/core/error.hpp"

namespace dapcf {

const char* toString(CertificateFailure f) {
  switch (f) {
    case CertificateFailure::kNone: return "none";
    case CertificateFailure::kSpeed: return "speed";
    case CertificateFailure::kAcceleration: return "acceleration";
    case CertificateFailure::kJerk: return "jerk";
    case CertificateFailure::kClearance: return "clearance";
    case CertificateFailure::kInvalid: return "invalid";
  }
  return "unknown";
}

void CertifierParams::validate() const {
  requireNonNegative("collision_radius_m", collision_radius_m);
  requireNonNegative("clearance_margin_m", clearance_margin_m);
  requireInRange("limit_tolerance", limit_tolerance, 0.0, 0.5);
  requirePositive("sample_dt_s", sample_dt_s);
}

TrajectoryCertifier::TrajectoryCertifier(const CertifierParams& params) { reset(params); }

void TrajectoryCertifier::reset(const CertifierParams& params) {
  params.validate();
  params_ = params;
}

Status TrajectoryCertifier::certify(const PolynomialTrajectory& traj, const ObstacleMap& map,
                                    const KinematicLimits& limits, CertificateReport* report, double from_s,
                                    bool kinematics) const noexcept {
  *report = CertificateReport();
  if (traj.empty() || !limits.v_max.valid() || !(limits.a_max_m_s2 > 0.0) || !(limits.j_max_m_s3 > 0.0) ||
      !std::isfinite(traj.duration()))
    return Status::kInvalidInput;
  const double t_begin = std::clamp(from_s, traj.startTime(), traj.endTime());
  const double t_end = traj.endTime();
  const double tol = 1.0 + params_.limit_tolerance;
  const double need = requiredClearance();
  report->min_clearance_m = std::numeric_limits<double>::infinity();
  report->max_speed_m_s = report->max_acc_m_s2 = report->max_jerk_m_s3 = report->max_speed_ratio = 0.0;
  report->failure = CertificateFailure::kNone;
  auto fail = [&](CertificateFailure f, double t) {
    if (report->failure == CertificateFailure::kNone) {
      report->failure = f;
      report->failure_time_s = t;
    }
  };
  const double half_voxel = 0.5 * map.resolution();
  double t = t_begin;
  for (;;) {
    const FlatOutput s = traj.sample(t);
    if (!s.p.allFinite() || !s.v.allFinite() || !s.a.allFinite() || !s.j.allFinite()) {
      fail(CertificateFailure::kInvalid, t);
      break;
    }
    const double d = map.distance(s.p);
    report->min_clearance_m = std::min(report->min_clearance_m, d);
    if (d < need || !map.isFree(s.p)) fail(CertificateFailure::kClearance, t);
    const double sp = s.v.norm(), ac = s.a.norm(), jk = s.j.norm();
    report->max_speed_m_s = std::max(report->max_speed_m_s, sp);
    report->max_acc_m_s2 = std::max(report->max_acc_m_s2, ac);
    report->max_jerk_m_s3 = std::max(report->max_jerk_m_s3, jk);
    if (kinematics) {
      const double vm = limits.v_max.at(t - traj.startTime());
      report->max_speed_ratio = std::max(report->max_speed_ratio, sp / vm);
      if (sp > vm * tol) fail(CertificateFailure::kSpeed, t);
      if (ac > limits.a_max_m_s2 * tol) fail(CertificateFailure::kAcceleration, t);
      if (jk > limits.j_max_m_s3 * tol) fail(CertificateFailure::kJerk, t);
    }
    if (t >= t_end) break;
    // Step in time, but never more than half a voxel along the path.
    const double dt = sp > 1e-9 ? std::min(params_.sample_dt_s, half_voxel / sp) : params_.sample_dt_s;
    t = std::min(t + dt, t_end);
  }
  report->certified = report->failure == CertificateFailure::kNone;
  return report->certified ? Status::kOk : Status::kInfeasible;
}

}  // namespace dapcf
