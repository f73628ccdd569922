#pragma once
// Fixed-rate loops on their own threads under one of two clocks (DESIGN §4.8):
//  - lockstep: simulated time advances in ticks (1 ms default); at tick k every loop due at k
//    (k ≡ phase mod period) runs — loops with a budget on their own thread, overlapping later
//    ticks; the others on the executor's thread, since their outputs are only seen after the
//    tick — then every channel (mailbox.hpp) is committed. As fast as the CPU allows and
//    bit-reproducible, since no loop sees another's output of the same tick.
//  - real time: each loop sleeps to absolute deadlines t0 + phase + k·period on the steady
//    clock and runs at once; channels are immediate.
// Deadline misses: in lockstep a step whose CPU time (its thread's) exceeds its period, i.e.
// whose computation would not fit its period in real time; wall time there would also count
// the other loops and processes sharing the cores. In real time a step that ends after its
// next release.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "dapcf/runtime/clock.hpp"
#include "dapcf/runtime/mailbox.hpp"

namespace dapcf {

enum class ClockMode { kLockstep = 0, kRealTime = 1 };

struct LoopSpec {
  std::string name;
  double rate_hz = 0.0;
  double phase_s = 0.0;                  // first release, and offset of every release
  std::function<void(double t_s)> step;  // called with the release time
  // Lockstep only: > 0 lets the step overlap the following ticks, which keep running on the
  // other loops; the executor waits for it at release + budget_s (at the latest before its next
  // release). Such a step must not write mailboxes (commit time would depend on the machine);
  // it may write state it owns or guards, read by loops that run after its budget. 0 = the step
  // completes within its own tick.
  double budget_s = 0.0;
  // Real time only: SCHED_FIFO priority of the loop's thread (1..99), 0 = default scheduler.
  int realtime_priority = 0;
};

struct LoopSummary {
  std::string name;
  double rate_hz = 0.0;
  std::uint64_t steps = 0;
  std::uint64_t deadline_misses = 0;
  double mean_latency_ms = 0.0;
  double max_latency_ms = 0.0;
};

class Executor {
 public:
  Executor(ClockMode mode, double tick_s = 1e-3);
  ~Executor();
  Executor(const Executor&) = delete;
  Executor& operator=(const Executor&) = delete;

  // Set-up (before run). Rates must divide the tick rate; throws ConfigError otherwise.
  int addLoop(LoopSpec spec);
  void addChannel(Committable* channel);
  // Real time: SCHED_FIFO for the loops at ≥ min_rate_hz, rate-monotonic (the faster loop gets
  // the higher priority) from base upwards; slower loops keep the default scheduler, since they
  // compute for milliseconds and must not starve other threads. base 0: none. After addLoop.
  void useRateMonotonicPriorities(int base, double min_rate_hz);

  // Runs until duration_s of (simulated or wall) time or until stop(). Rethrows the first
  // exception a loop step threw, after stopping every loop.
  void run(double duration_s);
  // Thread-safe; callable from a loop step. The current tick completes first.
  void stop() noexcept { stop_.store(true); }
  bool stopping() const noexcept { return stop_.load(); }

  ClockMode mode() const { return mode_; }
  double tick() const { return tick_; }
  int numLoops() const { return static_cast<int>(loops_.size()); }
  const std::string& loopName(int i) const { return loops_[i]->spec.name; }
  LoopStats stats(int i) const;
  double simulatedSeconds() const { return sim_seconds_; }
  // Per-loop counts and latencies, in the order the loops were added.
  std::vector<LoopSummary> summaries() const;
  double wallSeconds() const { return wall_seconds_; }

 private:
  struct Loop {
    LoopSpec spec;
    std::int64_t period_ticks = 1;
    std::int64_t phase_ticks = 0;
    std::thread thread;
    std::mutex m;
    std::condition_variable cv;
    std::uint64_t released = 0;  // generation counters (lockstep)
    std::uint64_t done = 0;
    std::int64_t budget_ticks = 0;
    std::int64_t wait_tick = -1;  // lockstep: tick at which an overlapping step must be complete
    bool in_flight = false;       // guarded by master_m_
    double t = 0.0;
    LoopStats stats;
    mutable std::mutex stats_m;
  };

  void runLockstep(double duration_s);
  void runRealTime(double duration_s);
  void lockstepWorker(Loop* loop);
  void realTimeWorker(Loop* loop, DeadlineTimer::Clock::time_point t0, double duration_s);
  void callStep(Loop* loop, double t) noexcept;

  ClockMode mode_;
  double tick_;
  std::vector<std::unique_ptr<Loop>> loops_;
  std::vector<Committable*> channels_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> quit_{false};
  std::mutex master_m_;
  std::condition_variable master_cv_;
  int outstanding_ = 0;  // synchronous steps of the current tick still running
  std::mutex error_m_;
  std::exception_ptr error_;
  double sim_seconds_ = 0.0;
  double wall_seconds_ = 0.0;
};

}  // namespace dapcf
