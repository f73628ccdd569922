#include "dapcf/planning/speed_scheduler.hpp"

#include <gtest/gtest.h>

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
