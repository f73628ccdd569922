#include "dapcf/runtime/clock.hpp"

#include <pthread.h>
#include <sched.h>

#include <thread>

#include "dapcf/core/error.hpp"

namespace dapcf {

bool setThreadRealtimePriority(int priority) noexcept {
  if (priority < 1 || priority > 99) return false;
  sched_param sp{};
  sp.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
}

DeadlineTimer::DeadlineTimer(double period_s) : period_s_(period_s) { requirePositive("period_s", period_s); }

void DeadlineTimer::start(Clock::time_point t0) { t0_ = t0; }

DeadlineTimer::Clock::time_point DeadlineTimer::waitForRelease(std::uint64_t k) const {
  const auto release = t0_ + std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(static_cast<double>(k) * period_s_));
  std::this_thread::sleep_until(release);
  return release;
}

}  // namespace dapcf
