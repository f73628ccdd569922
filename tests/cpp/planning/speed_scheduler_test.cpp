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
  // Paper Table III mean intensities 1.80 / 1.50 / 1.91 → speeds near its 0.47 / 0.64 / 0.50 m/s.
  EXPECT_NEAR(s.limit(1.80), 0.47, 0.06);
  EXPECT_NEAR(s.limit(1.50), 0.64, 0.06);
  EXPECT_NEAR(s.limit(1.91), 0.50, 0.06);
}

TEST(SpeedScheduler, ChangeFlagAgainstCommittedLimit) {
  SpeedScheduler s;
  SpeedLimit out;
  ASSERT_EQ(s.step(0.0, 1.5, &out), Status::kOk);
  EXPECT_TRUE(out.changed);  // nothing committed yet
  s.commit(out.v_max_m_s);
  ASSERT_EQ(s.step(0.1, 1.6, &out), Status::kOk);
  EXPECT_FALSE(out.changed);  // 0.03 m/s below the threshold
  ASSERT_EQ(s.step(0.2, 2.0, &out), Status::kOk);
  EXPECT_TRUE(out.changed);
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
