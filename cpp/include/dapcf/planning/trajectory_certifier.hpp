#pragma once
// Dense certificate of a planned trajectory: speed ≤ v_max(t), ‖acc‖ ≤ a_max,
// ‖jerk‖ ≤ j_max (each with a small relative tolerance) and clearance: the distance field at
// the centre of mass ≥ collision radius + margin (vehicle collision cylinder radius 0.195 m,
// DESIGN §2), sampled every sample_dt_s and at most every half voxel along the path. Unknown
// space is an obstacle (ObstacleMap). A failed certificate is a planning failure: the planner
// never hands out an uncertified trajectory.
#include "dapcf/core/status.hpp"
#include "dapcf/model/trajectory.hpp"
#include "dapcf/planning/minco.hpp"
#include "dapcf/planning/obstacle_map.hpp"

namespace dapcf {

struct CertifierParams {
  double collision_radius_m = 0.195;
  double clearance_margin_m = 0.005;
  double limit_tolerance = 0.03;   // relative slack on v/a/j limits (sampling, rounding)
  double sample_dt_s = 0.005;
  // The one description of the fields (core/params.hpp): bindings, YAML, docs/parameters.md.
  template <class V>
  static void describe(V& v) {
    v.field("collision_radius_m", &CertifierParams::collision_radius_m, "vehicle radius the clearance is checked against, m");
    v.field("clearance_margin_m", &CertifierParams::clearance_margin_m, "extra clearance beyond the radius, m");
    v.field("limit_tolerance", &CertifierParams::limit_tolerance, "relative slack on v/a/j limits (sampling, rounding)");
    v.field("sample_dt_s", &CertifierParams::sample_dt_s, "time step of the dense check, s");
  }
  void validate() const;
};

struct KinematicLimits {
  SpeedLimitProfile v_max;   // time relative to the trajectory start
  double a_max_m_s2 = 2.0;
  double j_max_m_s3 = 15.0;
};

enum class CertificateFailure : std::uint8_t { kNone = 0, kSpeed, kAcceleration, kJerk, kClearance, kInvalid };
const char* toString(CertificateFailure f);

struct CertificateReport {
  bool certified = false;
  CertificateFailure failure = CertificateFailure::kInvalid;
  double failure_time_s = kNaN;  // absolute time of the first violation
  double min_clearance_m = kNaN;
  double max_speed_m_s = kNaN, max_acc_m_s2 = kNaN, max_jerk_m_s3 = kNaN;
  double max_speed_ratio = kNaN;  // max over samples of ‖v‖ / v_max(t)
};

class TrajectoryCertifier {
 public:
  explicit TrajectoryCertifier(const CertifierParams& params = CertifierParams());
  void reset(const CertifierParams& params);
  const CertifierParams& params() const { return params_; }
  double requiredClearance() const { return params_.collision_radius_m + params_.clearance_margin_m; }

  // Checks [from_s, end] of the trajectory (from_s clamped to its span); with
  // kinematics == false only the clearance is checked (used for "does the remaining trajectory
  // still fit the updated map"). kOk if certified, kInfeasible otherwise, kInvalidInput for an
  // empty trajectory or invalid limits. The report is filled in every case.
  Status certify(const PolynomialTrajectory& traj, const ObstacleMap& map, const KinematicLimits& limits,
                 CertificateReport* report, double from_s = -1e300, bool kinematics = true) const noexcept;

 private:
  CertifierParams params_;
};

}  // namespace dapcf
