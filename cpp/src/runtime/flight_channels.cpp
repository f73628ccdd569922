#include "flight_channels.hpp"

#include "dapcf/core/error.hpp"
#include "dapcf/runtime/flight_system.hpp"

#include <algorithm>
#include <cmath>

namespace dapcf {

Eigen::AlignedBox3d buildFlightMap(FlightLoopState& s, const FlightParams& p, const MissionGeometry& g,
                                   const FlightSite& site, GoalArea* goal_area) {
  *goal_area = GoalArea();
  OccupancyMapParams map = p.map;
  if (p.map_bounds_from_world) {
    Vec3 lo = site.bounds_min_W.cwiseMin(g.ground_start_W).cwiseMin(g.goal_W);
    Vec3 hi = site.bounds_max_W.cwiseMax(g.start_W).cwiseMax(g.goal_W);
    map.bounds_min_W = lo - Vec3::Constant(p.map_margin_m);
    map.bounds_max_W = hi + Vec3::Constant(p.map_margin_m);
    map.validate();
  }
  s.map = std::make_unique<OccupancyMap>(map);
  if (p.mission.kind == MissionKind::kTunnel && p.geofence_enabled) {
    s.fence = std::make_unique<TunnelGeofence>(site.corridor, p.geofence);
    s.fenced_map = std::make_unique<GeofencedMap>(*s.map, *s.fence);
    if (p.map_geofence_only) {
      const TunnelGeofence* fence = s.fence.get();
      s.map->setRegion([fence](const Vec3& q) { return fence->inside(q); });
    }
    for (const Vec3& q : {g.ground_start_W, g.start_W, g.goal_W})
      if (!s.fence->inside(q)) throw ConfigError("geofence", "the mission's start or goal lies outside the tunnel geofence");
  }
  if (p.mission.kind == MissionKind::kTunnel && site.corridor) {
    *goal_area = tunnelGoalArea(*site.corridor, g, p.mission);
    if (!goal_area->empty()) {
      const GoalArea& a = *goal_area;
      s.map->setFreeWhere(a.boundsMin(), a.boundsMax(), [&a](const Vec3& q) { return a.contains(q); });
    }
  }
  const double hw = p.mission.initial_free_half_width_m;
  if (hw <= 0.0) return Eigen::AlignedBox3d();
  const Vec3 lo(g.start_W.x() - hw, g.start_W.y() - hw, g.ground_z_m + 0.02);
  const Vec3 hi(g.start_W.x() + hw, g.start_W.y() + hw, g.start_W.z() + hw);
  s.map->setBox(lo, hi, Occupancy::kFree);
  return Eigen::AlignedBox3d(lo, hi);
}

SupervisorInputs supervisorInputs(double t, const FlightChannels& ch, const ChannelContext& ctx) {
  const StateMsg st = ch.state.read();
  const TruthMsg truth = ch.truth.read();
  const PlannerMsg pm = ch.planner.read();
  SupervisorInputs in;
  in.t_s = t;
  in.state_valid = st.valid;
  in.p_W = st.est.state.p_W;
  in.v_W = st.est.state.v_W;
  in.a_W = tiltAcceleration(st.est.state.q_WB, ctx.gravity_m_s2);
  in.streams.odometry_age_s = st.est.odometry_age_s;
  in.streams.imu_age_s = st.est.imu_age_s;
  in.streams.rotor_speed_age_s = st.est.rotor_speed_age_s;
  in.streams.odometry_nonfinite = st.est.odometry_nonfinite;
  in.streams.odometry_jumped = st.odometry_jumped;
  in.streams.imu_saturated = st.imu_saturated;
  const double scan_t = ch.scan_t.read();
  in.scan_age_s = std::isfinite(scan_t) ? t - scan_t : kNaN;
  in.collided = truth.collided;
  in.contact_point_W = truth.contact.point_W;
  in.contact_normal_W = truth.contact.normal_W;
  in.contact_penetration_m = truth.contact.penetration_m;
  in.contact_speed_m_s = std::isfinite(truth.contact.speed_m_s) ? truth.contact.speed_m_s : truth.state.v_W.norm();
  in.stop_requested = ctx.stop_requested;
  in.vehicle_status = truth.vehicle_status;
  in.mpc_status = ch.rate.read().status;
  in.indi_status = ch.inner.read().rate_loop;
  in.planner = pm.report;
  const Corridor* corridor = ctx.site->corridor.get();
  if (st.valid && corridor) {
    in.tunnel_s_m = corridor->project(st.est.state.p_W).s_m;
    const CorridorLocation loc = corridor->locate(st.est.state.p_W);
    Vec3 lat = loc.lateral;
    lat.z() = 0.0;
    if (lat.norm() > 1e-6) in.to_centre_W = -loc.lateral_m * lat.normalized();
  }
  // A map distance older than two planner periods is not used.
  if (std::isfinite(pm.map_t_s) && t - pm.map_t_s <= 2.0 / ctx.planner_hz) {
    in.map_distance_m = pm.map_distance_m;
    in.away_from_obstacle_W = pm.away_W;
  }
  if (st.valid && ctx.fence) {
    in.geofence_slack_m = ctx.fence->slack(st.est.state.p_W);
  } else if (st.valid) {
    const Vec3 p = st.est.state.p_W;
    in.geofence_slack_m = std::min((p - ctx.site->bounds_min_W).minCoeff(), (ctx.site->bounds_max_W - p).minCoeff());
  }
  in.disturbance = ch.estimate.read().intensity;
  return in;
}

TelemetryRecord telemetryRecord(double t, const FlightChannels& ch, const ChannelContext& ctx,
                                const SupervisorDecision& d) {
  const StateMsg st = ch.state.read();
  const TruthMsg truth = ch.truth.read();
  const Corridor* corridor = ctx.site->corridor.get();
  TelemetryRecord r;
  r.t_s = t;
  r.phase = static_cast<int>(d.phase);
  if (truth.has_truth) {
    r.p_true = truth.state.p_W;
    r.v_true = truth.state.v_W;
    r.w_true = truth.state.w_B;
    r.q_true = truth.state.q_WB;
    r.f_true_W = truth.disturbance.force_W;
    r.tau_true_B = truth.disturbance.torque_B;
    r.clearance_m = truth.clearance_m;
    if (corridor) r.tunnel_s_m = corridor->project(truth.state.p_W).s_m;
  } else if (corridor && st.est.state.p_W.allFinite()) {
    // A vehicle without ground truth (MAVLink): tunnel progress from the estimate.
    r.tunnel_s_m = corridor->project(st.est.state.p_W).s_m;
  }
  r.p_est = st.est.state.p_W;
  r.v_est = st.est.state.v_W;
  r.q_est = st.est.state.q_WB;
  r.position_std_max_m = st.est.position_std_max_m;
  r.degenerate_directions = st.est.degenerate_directions;
  if (d.trajectory) {
    const FlatOutput f = d.trajectory->sample(t);
    r.p_ref = f.p;
    r.v_ref = f.v;
    r.a_ref = f.a;
  }
  const DisturbanceEstimate est = ch.estimate.read();
  r.f_hat_W = est.f_ext_W;
  r.tau_hat_B = est.tau_ext_B;
  r.intensity = est.intensity;
  r.peak_intensity = est.peak_intensity;
  r.v_max_m_s = ch.vmax.read().v_max_m_s;
  const RotorCommand rc = ch.rotor_cmd.read();
  r.thrust_cmd_N = rc.thrust_N;
  r.rpm_cmd = rc.rpm;
  const RateMsg rate = ch.rate.read();
  r.w_des_B = rate.rate.w_des_B;
  r.collective_N = rate.rate.collective_thrust_N;
  r.mpc_solve_ms = rate.solve_ms;
  r.mpc_status = static_cast<int>(rate.status);
  r.mpc_iterations = rate.iterations;
  r.controller = rate.from_fallback ? 1 : 0;
  r.rate_loop_status = static_cast<int>(ch.inner.read().rate_loop);
  r.vehicle_status = static_cast<int>(truth.vehicle_status);
  r.map_distance_m = ch.planner.read().map_distance_m;
  return r;
}

}  // namespace dapcf
