#include "dapcf/runtime/executor.hpp"

#include <gtest/gtest.h>
#include <time.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "dapcf/core/error.hpp"

namespace dapcf {
namespace {

TEST(Executor, LockstepReleasesEveryLoopAtItsRateAndPhase) {
  Executor e(ClockMode::kLockstep, 1e-3);
  std::vector<double> fast, slow;
  e.addLoop({"fast", 1000.0, 0.0, [&](double t) { fast.push_back(t); }});
  e.addLoop({"slow", 10.0, 0.05, [&](double t) { slow.push_back(t); }});
  e.run(1.0);
  EXPECT_EQ(fast.size(), 1001u);
  ASSERT_EQ(slow.size(), 10u);
  EXPECT_NEAR(slow.front(), 0.05, 1e-12);
  EXPECT_NEAR(slow.back(), 0.95, 1e-12);
  EXPECT_EQ(e.stats(0).steps, 1001u);
}

// A producer at 1 kHz and a consumer at 500 Hz exchange through a mailbox: in lockstep the
// consumer always sees the value of the previous tick, whatever order the threads ran in.
TEST(Executor, LockstepChannelsAreCommittedAtTheTickBarrier) {
  for (int run = 0; run < 5; ++run) {
    Executor e(ClockMode::kLockstep, 1e-3);
    Mailbox<double> box(-1.0);
    SampleQueue<double> q(16);
    e.addChannel(&box);
    e.addChannel(&q);
    std::vector<double> seen, drained;
    e.addLoop({"producer", 1000.0, 0.0, [&](double t) {
                 box.write(t);
                 q.push(t);
               }});
    e.addLoop({"consumer", 500.0, 0.0, [&](double t) {
                 seen.push_back(box.read() - t);
                 q.drain([&](double v) { drained.push_back(v); });
               }});
    e.run(0.1);
    ASSERT_EQ(seen.size(), 51u);
    EXPECT_DOUBLE_EQ(seen[0], -1.0);  // nothing committed before the first barrier
    for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_NEAR(seen[i], -1e-3, 1e-12);
    // Every sample arrives exactly once, in order.
    ASSERT_EQ(drained.size(), 100u);
    for (std::size_t i = 0; i < drained.size(); ++i) EXPECT_NEAR(drained[i], 1e-3 * i, 1e-12);
  }
}

// Lockstep deadline misses count a step's own computation (its thread's CPU time), not the wall
// time that other threads and processes on the same cores add: a 1 kHz step that sleeps 3 ms
// misses nothing, one that computes for 3 ms misses every time.
TEST(Executor, LockstepMissesCountTheStepsCpuTimeNotItsWallTime) {
  Executor e(ClockMode::kLockstep, 1e-3);
  e.addLoop({"sleeper", 1000.0, 0.0, [](double) { std::this_thread::sleep_for(std::chrono::milliseconds(3)); }});
  e.addLoop({"worker", 100.0, 0.0, [](double) {
               timespec t0{}, t{};
               clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t0);
               do clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
               while ((t.tv_sec - t0.tv_sec) * 1e3 + (t.tv_nsec - t0.tv_nsec) * 1e-6 < 12.0);
             }});
  e.run(0.02);
  EXPECT_EQ(e.stats(0).steps, 21u);
  EXPECT_EQ(e.stats(0).deadline_misses, 0u);
  EXPECT_LT(e.stats(0).max_latency_s, 1e-3);
  EXPECT_EQ(e.stats(1).steps, 3u);
  EXPECT_EQ(e.stats(1).deadline_misses, 3u);
  EXPECT_GE(e.stats(1).max_latency_s, 12e-3);
}

TEST(Executor, StopEndsTheRunAfterTheCurrentTick) {
  Executor e(ClockMode::kLockstep, 1e-3);
  int n = 0;
  e.addLoop({"stopper", 1000.0, 0.0, [&](double t) {
               ++n;
               if (t >= 0.0095) e.stop();
             }});
  e.run(10.0);
  EXPECT_EQ(n, 11);
  EXPECT_NEAR(e.simulatedSeconds(), 0.010, 1e-12);
}

TEST(Executor, ExceptionsInALoopStopTheRunAndAreRethrown) {
  Executor e(ClockMode::kLockstep, 1e-3);
  int other = 0;
  e.addLoop({"bad", 100.0, 0.0, [&](double t) {
               if (t > 0.05) throw std::runtime_error("boom");
             }});
  e.addLoop({"other", 1000.0, 0.0, [&](double) { ++other; }});
  EXPECT_THROW(e.run(1.0), std::runtime_error);
  EXPECT_LT(other, 100);
}

TEST(Executor, RealTimeRunsOnTheWallClockAndCountsSteps) {
  Executor e(ClockMode::kRealTime, 1e-3);
  std::atomic<int> a{0}, b{0};
  Mailbox<int> box(0);
  e.addChannel(&box);
  e.addLoop({"a", 200.0, 0.0, [&](double) { box.write(++a); }});
  e.addLoop({"b", 50.0, 0.0, [&](double) { b = box.read(); }});
  e.run(0.2);
  EXPECT_EQ(a.load(), 41);  // releases at 0, 5, ..., 200 ms
  EXPECT_GT(b.load(), 0);   // immediate channels: visible at once
  EXPECT_GE(e.wallSeconds(), 0.19);
}

TEST(Executor, RejectsRatesThatDoNotDivideTheTick) {
  Executor e(ClockMode::kLockstep, 1e-3);
  EXPECT_THROW(e.addLoop({"odd", 300.0, 0.0, [](double) {}}), ConfigError);
  EXPECT_THROW(e.addLoop({"none", 100.0, 0.0, nullptr}), ConfigError);
}

}  // namespace
}  // namespace dapcf

namespace dapcf {
namespace {

// An overlapping step runs while later ticks go on, is complete by release + budget, and the
// run stays deterministic: what it wrote is seen by a loop that runs after the budget.
TEST(Executor, OverlappingStepsFinishWithinTheirBudget) {
  for (int run = 0; run < 3; ++run) {
    Executor e(ClockMode::kLockstep, 1e-3);
    std::mutex m;
    double last_fast_t = 0.0;
    std::atomic<int> slow_done{0};
    int seen_by_reader = -1;
    std::vector<int> reader_log;
    e.addLoop({"fast", 1000.0, 0.0, [&](double t) {
                 std::lock_guard<std::mutex> lock(m);
                 last_fast_t = t;
               }});
    LoopSpec slow{"slow", 10.0, 0.002, [&](double) {
                    std::this_thread::sleep_for(std::chrono::milliseconds(3));
                    ++slow_done;
                  }};
    slow.budget_s = 0.04;
    e.addLoop(slow);
    e.addLoop({"reader", 10.0, 0.05, [&](double) {
                 seen_by_reader = slow_done.load();
                 reader_log.push_back(seen_by_reader);
               }});
    e.run(0.5);
    EXPECT_EQ(slow_done.load(), 5);
    ASSERT_EQ(reader_log.size(), 5u);
    for (std::size_t i = 0; i < reader_log.size(); ++i) EXPECT_EQ(reader_log[i], static_cast<int>(i) + 1);
    EXPECT_NEAR(last_fast_t, 0.5, 1e-12);
  }
  Executor e(ClockMode::kLockstep, 1e-3);
  LoopSpec bad{"bad", 10.0, 0.0, [](double) {}};
  bad.budget_s = -1.0;
  EXPECT_THROW(e.addLoop(bad), ConfigError);
}

}  // namespace
}  // namespace dapcf
