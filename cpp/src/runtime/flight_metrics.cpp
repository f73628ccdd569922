#include "dapcf/runtime/flight_metrics.hpp"

#include <algorithm>
#include <cmath>

#include "dapcf/runtime/mission.hpp"

namespace dapcf {

namespace {

bool airborne(int phase) {
  const auto p = static_cast<MissionPhase>(phase);
  return p != MissionPhase::kLanded && p != MissionPhase::kAborted && p != MissionPhase::kEmergency;
}

struct Accumulator {
  double sum = 0.0, sum2 = 0.0, max = 0.0;
  std::uint64_t n = 0;
  void add(double x) {
    sum += x;
    sum2 += x * x;
    max = std::max(max, x);
    ++n;
  }
  double mean() const { return n > 0 ? sum / static_cast<double>(n) : kNaN; }
  double rms() const { return n > 0 ? std::sqrt(sum2 / static_cast<double>(n)) : kNaN; }
};

// Below this horizontal reference speed the direction of travel is undefined (hover, turn on
// the spot): the whole horizontal error counts as lateral.
constexpr double kTravelSpeedMin = 0.05;

// |e_z| and the horizontal error across the reference's horizontal direction of travel.
void splitError(const Vec3& e, const Vec3& v_ref, double* lateral, double* vertical) {
  *vertical = std::abs(e.z());
  const Eigen::Vector2d eh = e.head<2>(), vh = v_ref.head<2>();
  const double speed = vh.norm();
  if (!(speed >= kTravelSpeedMin)) {
    *lateral = eh.norm();
    return;
  }
  const Eigen::Vector2d t = vh / speed;
  *lateral = std::abs(t.x() * eh.y() - t.y() * eh.x());
}

}  // namespace

FlightMetrics summarize(const std::vector<TelemetryRecord>& telemetry, const MetricsWindow& w) {
  FlightMetrics out;
  Accumulator err, lateral, vertical, speed, disturbance, odo, v_max;
  double v_max_min = kNaN;
  std::uint64_t tracked_n = 0, degenerate_n = 0;
  double max_verr = 0.0;
  const double L = w.tunnel_length_m;
  for (const TelemetryRecord& r : telemetry) {
    if (std::isfinite(r.clearance_m)) {
      // Tunnel missions: record s is the true position's arc length when the truth is known.
      const bool inside = !w.tunnel || (std::isfinite(r.tunnel_s_m) && r.tunnel_s_m >= 0.0 && r.tunnel_s_m <= L);
      double& m = inside ? out.min_clearance_m : out.min_clearance_outside_m;
      if (!(r.clearance_m >= m)) m = r.clearance_m;
    }
    const auto ph = static_cast<MissionPhase>(r.phase);
    const bool mission_leg = ph == MissionPhase::kApproach || ph == MissionPhase::kTraverse || ph == MissionPhase::kExit;
    if (mission_leg && std::isfinite(r.map_distance_m) && !(r.map_distance_m >= out.min_map_distance_m))
      out.min_map_distance_m = r.map_distance_m;
    const bool tracked = w.tunnel ? airborne(r.phase) : (r.t_s >= w.t0_s && r.t_s <= w.t1_s);
    if (tracked) {
      ++tracked_n;
      if (r.degenerate_directions > 0) ++degenerate_n;
      if (r.p_true.allFinite() && r.p_est.allFinite()) odo.add((r.p_est - r.p_true).norm());
    }
    if (tracked && r.p_true.allFinite() && r.p_ref.allFinite()) {
      const Vec3 e = r.p_true - r.p_ref;
      err.add(e.norm());
      double lat = 0.0, vert = 0.0;
      splitError(e, r.v_ref.allFinite() ? r.v_ref : Vec3::Zero(), &lat, &vert);
      lateral.add(lat);
      vertical.add(vert);
      if (r.v_ref.allFinite()) max_verr = std::max(max_verr, (r.v_true - r.v_ref).norm());
    }
    const bool s_known = std::isfinite(r.tunnel_s_m);
    const bool in_segment = w.tunnel ? (s_known && r.tunnel_s_m >= 0.0 && r.tunnel_s_m <= L && std::isnan(out.t_exit_s))
                                     : tracked;
    if (w.tunnel && std::isnan(out.t_entry_s) && s_known && r.tunnel_s_m >= 0.0) out.t_entry_s = r.t_s;
    if (w.tunnel && std::isfinite(out.t_entry_s) && std::isnan(out.t_exit_s) && s_known && r.tunnel_s_m >= L)
      out.t_exit_s = r.t_s;
    if (in_segment && r.v_true.allFinite()) {
      speed.add(r.v_true.norm());
      if (std::isfinite(r.intensity)) disturbance.sum += r.intensity;
      ++disturbance.n;
      if (std::isfinite(r.v_max_m_s)) {
        v_max.add(r.v_max_m_s);
        if (!(r.v_max_m_s >= v_max_min)) v_max_min = r.v_max_m_s;
      }
    }
  }
  if (err.n > 0) {
    const double n = static_cast<double>(err.n);
    out.tracking_rmse_m = std::sqrt(err.sum2 / n);
    out.mean_tracking_error_m = err.sum / n;
    out.std_tracking_error_m = std::sqrt(std::max(0.0, err.sum2 / n - out.mean_tracking_error_m * out.mean_tracking_error_m));
    out.max_tracking_error_m = err.max;
    out.max_velocity_error_m_s = max_verr;
    out.tracked_samples = err.n;
    out.lateral_error_rms_m = lateral.rms();
    out.lateral_error_max_m = lateral.max;
    out.vertical_error_rms_m = vertical.rms();
    out.vertical_error_max_m = vertical.max;
  }
  if (odo.n > 0) {
    out.odometry_error_rms_m = std::sqrt(odo.sum2 / static_cast<double>(odo.n));
    out.odometry_error_max_m = odo.max;
  }
  if (tracked_n > 0) out.degenerate_time_fraction = static_cast<double>(degenerate_n) / static_cast<double>(tracked_n);
  if (speed.n > 0) {
    out.avg_speed_m_s = speed.mean();
    out.max_speed_m_s = speed.max;
    out.avg_disturbance = disturbance.mean();
  }
  if (v_max.n > 0) {
    out.v_max_min_m_s = v_max_min;
    out.v_max_mean_m_s = v_max.mean();
  }
  out.traversed = std::isfinite(out.t_exit_s);
  out.time_to_exit_s = out.t_exit_s;
  out.duration_s = w.tunnel ? (out.traversed ? out.t_exit_s - out.t_entry_s : kNaN) : (w.t1_s - w.t0_s);
  return out;
}

void FlightSummary::setFigures(const FlightMetrics& m) {
  min_clearance_m = m.min_clearance_m;
  min_clearance_outside_m = m.min_clearance_outside_m;
  min_map_distance_m = m.min_map_distance_m;
  tracking_rmse_m = m.tracking_rmse_m;
  max_tracking_error_m = m.max_tracking_error_m;
  max_velocity_error_m_s = m.max_velocity_error_m_s;
  lateral_error_rms_m = m.lateral_error_rms_m;
  lateral_error_max_m = m.lateral_error_max_m;
  vertical_error_rms_m = m.vertical_error_rms_m;
  vertical_error_max_m = m.vertical_error_max_m;
  time_to_exit_s = m.time_to_exit_s;
  odometry_error_rms_m = m.odometry_error_rms_m;
  odometry_error_max_m = m.odometry_error_max_m;
  degenerate_time_fraction = m.degenerate_time_fraction;
  avg_speed_m_s = m.avg_speed_m_s;
  max_speed_m_s = m.max_speed_m_s;
  avg_disturbance = m.avg_disturbance;
  v_max_min_m_s = m.v_max_min_m_s;
  v_max_mean_m_s = m.v_max_mean_m_s;
  duration_s = m.duration_s;
}

}  // namespace dapcf
