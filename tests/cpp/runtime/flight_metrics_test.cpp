#include "dapcf/runtime/flight_metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "dapcf/runtime/mission.hpp"

namespace dapcf {
namespace {

// A tunnel flight along +x at 0.5 m/s through a 1 m tunnel, 0.02 m to the side of its
// reference, sampled at 100 Hz, landing (and later landed) after the exit.
std::vector<TelemetryRecord> straightFlight() {
  std::vector<TelemetryRecord> out;
  for (int i = 0; i <= 400; ++i) {
    TelemetryRecord r;
    r.t_s = 0.01 * i;
    const double x = -0.5 + 0.5 * r.t_s;
    r.phase = static_cast<int>(r.t_s < 3.5 ? MissionPhase::kTraverse : MissionPhase::kLanded);
    r.p_true = Vec3(x, 0.02, 0.3);
    r.v_true = Vec3(0.5, 0.0, 0.0);
    r.p_ref = Vec3(x, 0.0, 0.3);
    r.v_ref = Vec3(0.5, 0.1, 0.0);
    r.tunnel_s_m = x;
    r.intensity = x >= 0.0 && x <= 1.0 ? 2.0 : 10.0;
    r.clearance_m = 0.1 - 0.01 * std::abs(x - 0.5);
    out.push_back(r);
  }
  return out;
}

TEST(FlightMetrics, TunnelTraverseFromEntryToExit) {
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics m = summarize(straightFlight(), w);
  EXPECT_TRUE(m.traversed);
  EXPECT_NEAR(m.t_entry_s, 1.0, 1e-9);
  EXPECT_NEAR(m.t_exit_s, 3.0, 1e-9);
  EXPECT_NEAR(m.duration_s, 2.0, 1e-9);
  EXPECT_NEAR(m.avg_speed_m_s, 0.5, 1e-12);
  EXPECT_NEAR(m.avg_disturbance, 2.0, 1e-12);  // only inside the tunnel
}

TEST(FlightMetrics, TrackingOverAirborneSamplesOnly) {
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics m = summarize(straightFlight(), w);
  EXPECT_NEAR(m.tracking_rmse_m, 0.02, 1e-12);
  EXPECT_NEAR(m.mean_tracking_error_m, 0.02, 1e-12);
  EXPECT_NEAR(m.std_tracking_error_m, 0.0, 1e-6);
  EXPECT_NEAR(m.max_velocity_error_m_s, 0.1, 1e-12);
  EXPECT_EQ(m.tracked_samples, 350u);  // the landed samples are not tracked
  // Inside the tunnel (0 ≤ s ≤ 1) the clearance is lowest at its ends, 0.095 m; outside it
  // (take-off before the entry, after the exit) at x = 1.5 m, 0.09 m, which must not count.
  EXPECT_NEAR(m.min_clearance_m, 0.1 - 0.01 * 0.5, 1e-12);
  EXPECT_NEAR(m.min_clearance_outside_m, 0.1 - 0.01 * 1.0, 1e-12);
}

// The estimate 3 cm above the truth for the first 100 tracked samples, 4 cm for the next 250,
// a degenerate odometry direction over the last 70 of them; the landed samples (with a 1 m
// error and a degenerate flag) are not counted.
TEST(FlightMetrics, OdometryErrorAndDegenerateTimeOverTrackedSamples) {
  std::vector<TelemetryRecord> t = straightFlight();
  for (std::size_t i = 0; i < t.size(); ++i) {
    const bool landed = i >= 350;
    t[i].p_est = t[i].p_true + Vec3(0.0, 0.0, landed ? 1.0 : (i < 100 ? 0.03 : 0.04));
    t[i].degenerate_directions = (i >= 280) ? 1 : 0;
  }
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics m = summarize(t, w);
  EXPECT_NEAR(m.odometry_error_rms_m, std::sqrt((100 * 0.03 * 0.03 + 250 * 0.04 * 0.04) / 350.0), 1e-12);
  EXPECT_NEAR(m.odometry_error_max_m, 0.04, 1e-12);
  EXPECT_NEAR(m.degenerate_time_fraction, 70.0 / 350.0, 1e-12);
  FlightSummary s;
  s.setFigures(m);
  EXPECT_EQ(s.odometry_error_rms_m, m.odometry_error_rms_m);
  EXPECT_EQ(s.degenerate_time_fraction, m.degenerate_time_fraction);
  // No estimate (a log without one): no error figure, but the degenerate share still counts.
  for (auto& r : t) r.p_est = nanVec3();
  EXPECT_TRUE(std::isnan(summarize(t, w).odometry_error_rms_m));
}

// An error of (0.01, 0.03, −0.02) m against a reference moving along +x: 3 cm lateral (across
// the direction of travel, the along-track 1 cm does not count) and 2 cm vertical; moving along
// +y instead, the lateral part is the 1 cm in x. A hovering reference counts the whole
// horizontal error. Time to exit is from the flight's start.
TEST(FlightMetrics, ErrorSplitIntoLateralAndVerticalAcrossTheDirectionOfTravel) {
  auto flight = [](const Vec3& v_ref) {
    std::vector<TelemetryRecord> t = straightFlight();
    for (auto& r : t) {
      r.p_true = r.p_ref + Vec3(0.01, 0.03, -0.02);
      r.v_ref = v_ref;
    }
    return t;
  };
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics along_x = summarize(flight(Vec3(0.5, 0.0, 0.0)), w);
  EXPECT_NEAR(along_x.lateral_error_rms_m, 0.03, 1e-12);
  EXPECT_NEAR(along_x.lateral_error_max_m, 0.03, 1e-12);
  EXPECT_NEAR(along_x.vertical_error_rms_m, 0.02, 1e-12);
  EXPECT_NEAR(along_x.vertical_error_max_m, 0.02, 1e-12);
  const FlightMetrics along_y = summarize(flight(Vec3(0.0, -0.4, 0.3)), w);
  EXPECT_NEAR(along_y.lateral_error_rms_m, 0.01, 1e-12);
  const FlightMetrics hover = summarize(flight(Vec3(0.0, 0.0, 0.2)), w);
  EXPECT_NEAR(hover.lateral_error_rms_m, std::hypot(0.01, 0.03), 1e-12);
  EXPECT_NEAR(along_x.time_to_exit_s, 3.0, 1e-9);
  FlightSummary s;
  s.setFigures(along_x);
  EXPECT_EQ(s.lateral_error_max_m, along_x.lateral_error_max_m);
  EXPECT_EQ(s.vertical_error_rms_m, along_x.vertical_error_rms_m);
  EXPECT_EQ(s.time_to_exit_s, along_x.time_to_exit_s);
}

// The risk function's speed limit, 0.6 + 0.2·s m/s inside the tunnel and 0.3 m/s outside it
// (take-off and landing hold a low limit): the figures see only the traverse, minimum 0.6 at
// the entry and mean 0.7 (uniform samples in s); a sample without a limit does not count.
TEST(FlightMetrics, SpeedLimitOverTheTraverse) {
  std::vector<TelemetryRecord> t = straightFlight();
  for (auto& r : t) r.v_max_m_s = r.tunnel_s_m >= 0.0 && r.tunnel_s_m <= 1.0 ? 0.6 + 0.2 * r.tunnel_s_m : 0.3;
  t[150].v_max_m_s = kNaN;  // s = 0.25
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics m = summarize(t, w);
  EXPECT_NEAR(m.v_max_min_m_s, 0.6, 1e-9);
  EXPECT_NEAR(m.v_max_mean_m_s, 0.7, 1e-3);
  FlightSummary s;
  s.setFigures(m);
  EXPECT_EQ(s.v_max_min_m_s, m.v_max_min_m_s);
  EXPECT_EQ(s.v_max_mean_m_s, m.v_max_mean_m_s);
  for (auto& r : t) r.v_max_m_s = kNaN;  // a log without the limit
  EXPECT_TRUE(std::isnan(summarize(t, w).v_max_min_m_s));
  EXPECT_TRUE(std::isnan(summarize(t, w).v_max_mean_m_s));
}

TEST(FlightMetrics, NoExitIsNoTraverse) {
  std::vector<TelemetryRecord> t = straightFlight();
  t.resize(250);  // ends at x = 0.74
  MetricsWindow w;
  w.tunnel_length_m = 1.0;
  const FlightMetrics m = summarize(t, w);
  EXPECT_FALSE(m.traversed);
  EXPECT_TRUE(std::isnan(m.duration_s));
  EXPECT_TRUE(std::isnan(m.time_to_exit_s));
}

TEST(FlightMetrics, TrajectoryWindow) {
  MetricsWindow w;
  w.tunnel = false;
  w.t0_s = 1.0;
  w.t1_s = 2.0;
  const FlightMetrics m = summarize(straightFlight(), w);
  EXPECT_EQ(m.tracked_samples, 101u);
  EXPECT_NEAR(m.duration_s, 1.0, 1e-12);
  EXPECT_NEAR(m.avg_speed_m_s, 0.5, 1e-12);
}

}  // namespace
}  // namespace dapcf
