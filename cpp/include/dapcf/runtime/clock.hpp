#pragma once
// Clocks of the runtime (DESIGN §4.8): the runtime owns time; components get it as an argument.
// One code path, two clocks: lockstep (simulated time advanced by the runtime, as fast as the CPU
// allows, bit-reproducible) and real time (steady wall clock, loops sleep to absolute deadlines).
#include <chrono>
#include <cstdint>

namespace dapcf {

// Per-loop timing statistics: a deadline miss is a step that finished after the loop's next
// release time.
struct LoopStats {
  std::uint64_t steps = 0;
  std::uint64_t deadline_misses = 0;
  double max_latency_s = 0.0;   // real time: release → end of step; lockstep: the step's CPU time
  double sum_latency_s = 0.0;
  double meanLatency() const { return steps ? sum_latency_s / static_cast<double>(steps) : 0.0; }
  void record(double latency_s, double period_s) {
    ++steps;
    sum_latency_s += latency_s;
    if (latency_s > max_latency_s) max_latency_s = latency_s;
    if (latency_s > period_s) ++deadline_misses;
  }
};

// Sleeps to absolute deadlines t0 + k·period on the steady clock, so a slow step does not
// shift every later release (no drift as with relative sleeps).
// Puts the calling thread under SCHED_FIFO at `priority` (1..99): a real-time loop must not
// wait behind compute threads of the default scheduler on a small machine. false when the
// system does not permit it (no CAP_SYS_NICE); the thread then keeps the default scheduler.
bool setThreadRealtimePriority(int priority) noexcept;

class DeadlineTimer {
 public:
  using Clock = std::chrono::steady_clock;
  explicit DeadlineTimer(double period_s);
  void start(Clock::time_point t0);
  // Blocks until release k; returns the release time.
  Clock::time_point waitForRelease(std::uint64_t k) const;
  double period() const { return period_s_; }

 private:
  double period_s_;
  Clock::time_point t0_{};
};

}  // namespace dapcf
