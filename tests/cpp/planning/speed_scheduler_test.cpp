#include "dapcf/planning/speed_scheduler.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(SpeedScheduler, ClampedLinearMapOfThePeak) {
  SpeedScheduler s;
  const auto& p = s.params();
  EXPECT_DOUBLE_EQ(s.limit(0.0), p.v_nom_m_s);
  EXPECT_DOUBLE_EQ(s.limit(1.5), p.v_nom_m_s - p.alpha_v * 1.5);
  EXPECT_DOUBLE_EQ(s.limit(10.0), p.v_min_m_s);
  EXPECT_GT(s.limit(1.5), s.limit(1.9));  // more disturbance, slower
  // The calibration of the header: window peaks ≈ 4.3 in the 0.6 × 0.6 m tunnels and ≈ 3.2 in
  // the sloped one give limits between v_min and v_nom, faster in the taller tunnel.
  EXPECT_GT(s.limit(4.3), p.v_min_m_s);
  EXPECT_LT(s.limit(4.3), 0.6);
  EXPECT_GT(s.limit(3.2), s.limit(4.3) + 0.1);
}

double p_threshold(const SpeedScheduler& s) { return s.params().change_threshold_m_s; }

TEST(SpeedScheduler, ChangeFlagAgainstCommittedLimit) {
  SpeedScheduler s;
  SpeedLimit out;
  ASSERT_EQ(s.step(0.0, 1.5, &out), Status::kOk);
  EXPECT_TRUE(out.changed);  // nothing committed yet
  s.commit(out.v_max_m_s);
  const double d_small = 0.5 * p_threshold(s) / s.params().alpha_v;  // half the threshold
  ASSERT_EQ(s.step(0.1, 1.5 + d_small, &out), Status::kOk);
  EXPECT_FALSE(out.changed);
  ASSERT_EQ(s.step(0.2, 1.5 + 3.0 * d_small, &out), Status::kOk);
  EXPECT_TRUE(out.changed);  // 1.5 thresholds below the committed limit
}

TEST(SpeedScheduler, NonFiniteInputGivesTheSafeMinimum) {
  SpeedScheduler s;
  SpeedLimit out;
  EXPECT_EQ(s.step(0.0, kNaN, &out), Status::kInvalidInput);
  EXPECT_DOUBLE_EQ(out.v_max_m_s, s.params().v_min_m_s);
  EXPECT_EQ(s.step(0.0, -1.0, &out), Status::kInvalidInput);
  EXPECT_DOUBLE_EQ(out.v_max_m_s, s.params().v_min_m_s);
}

TEST(SpeedScheduler, OptionalTermsAreOffByDefault) {
  SpeedScheduler s;
  SpeedContext tight;
  tight.clearance_m = 0.0;
  tight.free_ahead_m = 0.1;
  tight.degenerate = true;
  EXPECT_DOUBLE_EQ(s.limit(1.5, tight), s.limit(1.5));  // the paper's function alone
}

TEST(SpeedScheduler, ClearanceTermSlowsNarrowPassages) {
  SpeedSchedulerParams p;
  p.clearance_term = true;
  SpeedScheduler s(p);
  SpeedContext c;
  c.clearance_m = 0.5 * (p.clearance_low_m + p.clearance_high_m);  // half way: half the span
  EXPECT_NEAR(s.limit(0.0, c), p.v_min_m_s + 0.5 * (p.v_nom_m_s - p.v_min_m_s), 1e-12);
  c.clearance_m = p.clearance_high_m + 0.1;
  EXPECT_DOUBLE_EQ(s.limit(0.0, c), p.v_nom_m_s);  // wide: the paper's function decides
  EXPECT_DOUBLE_EQ(s.limit(1.5, c), SpeedScheduler().limit(1.5));
  c.clearance_m = 0.04;
  const double narrow = s.limit(0.0, c);
  c.clearance_m = 0.08;
  EXPECT_LT(narrow, s.limit(0.0, c));  // narrower, slower (a wrong sign fails here)
  c.clearance_m = kNaN;
  EXPECT_DOUBLE_EQ(s.limit(0.0, c), p.v_min_m_s);  // unknown: the safe side
}

TEST(SpeedScheduler, PerceptionTermStopsInsideTheKnownFreeSpace) {
  SpeedSchedulerParams p;
  p.perception_term = true;
  SpeedScheduler s(p);
  SpeedContext c;
  c.free_ahead_m = 0.5;
  const double v = s.limit(0.0, c);
  // Reaction distance plus braking distance equals the known free length.
  EXPECT_NEAR(v * p.reaction_latency_s + v * v / (2.0 * p.brake_decel_m_s2), 0.5, 1e-12);
  EXPECT_LT(v, p.v_nom_m_s);
  c.free_ahead_m = 0.25;
  EXPECT_LT(s.limit(0.0, c), v);  // less known, slower
  c.free_ahead_m = std::numeric_limits<double>::infinity();  // the plan reaches the goal
  EXPECT_DOUBLE_EQ(s.limit(0.0, c), p.v_nom_m_s);
  c.degenerate = true;
  EXPECT_DOUBLE_EQ(s.limit(0.0, c), p.degenerate_v_max_m_s);
  c.free_ahead_m = 0.0;
  EXPECT_DOUBLE_EQ(s.limit(0.0, c), p.v_min_m_s);  // never below v_min: the plan itself brakes
}

TEST(SpeedScheduler, ValidateNamesField) {
  SpeedSchedulerParams p;
  p.v_min_m_s = 2.0;
  try {
    p.validate();
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.field(), "v_min_m_s");
  }
}

}  // namespace
}  // namespace dapcf
