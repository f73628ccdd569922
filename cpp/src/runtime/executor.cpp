#include "dapcf/runtime/executor.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "dapcf/core/error.hpp"

namespace dapcf {

Executor::Executor(ClockMode mode, double tick_s) : mode_(mode), tick_(tick_s) {
  requirePositive("tick_s", tick_s);
}

Executor::~Executor() {
  quit_.store(true);
  for (auto& l : loops_) {
    {
      std::lock_guard<std::mutex> lock(l->m);
    }
    l->cv.notify_all();
    if (l->thread.joinable()) l->thread.join();
  }
}

void Executor::useRateMonotonicPriorities(int base, double min_rate_hz) {
  requireInRange("realtime_priority", base, 0, 90);
  std::vector<double> rates;
  for (const auto& l : loops_)
    if (l->spec.rate_hz >= min_rate_hz) rates.push_back(l->spec.rate_hz);
  std::sort(rates.begin(), rates.end());
  rates.erase(std::unique(rates.begin(), rates.end()), rates.end());
  for (auto& l : loops_) {
    const auto it = std::find(rates.begin(), rates.end(), l->spec.rate_hz);
    l->spec.realtime_priority = base > 0 && it != rates.end() ? base + static_cast<int>(it - rates.begin()) : 0;
  }
}

int Executor::addLoop(LoopSpec spec) {
  const std::string field = "loops." + spec.name;
  requirePositive(field + ".rate_hz", spec.rate_hz);
  requireNonNegative(field + ".phase_s", spec.phase_s);
  if (!spec.step) throw ConfigError(field + ".step", "must be set");
  auto loop = std::make_unique<Loop>();
  const double period_ticks = 1.0 / (spec.rate_hz * tick_);
  loop->period_ticks = static_cast<std::int64_t>(std::llround(period_ticks));
  if (loop->period_ticks < 1 || std::abs(period_ticks - static_cast<double>(loop->period_ticks)) > 1e-6)
    throw ConfigError(field + ".rate_hz", "must divide the tick rate " + detail::str(1.0 / tick_) + " Hz");
  loop->phase_ticks = static_cast<std::int64_t>(std::llround(spec.phase_s / tick_));
  requireNonNegative(field + ".budget_s", spec.budget_s);
  loop->budget_ticks = std::min<std::int64_t>(static_cast<std::int64_t>(std::llround(spec.budget_s / tick_)),
                                              loop->period_ticks - 1);
  loop->spec = std::move(spec);
  loops_.push_back(std::move(loop));
  return static_cast<int>(loops_.size()) - 1;
}

void Executor::addChannel(Committable* channel) {
  if (channel == nullptr) throw ConfigError("channel", "must not be null");
  channels_.push_back(channel);
}

LoopStats Executor::stats(int i) const {
  std::lock_guard<std::mutex> lock(loops_[i]->stats_m);
  return loops_[i]->stats;
}

namespace {

// CPU time of the calling thread: what a lockstep step costs, whatever else shares the cores.
double threadCpuSeconds() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

void Executor::callStep(Loop* loop, double t) noexcept {
  const double cpu0 = mode_ == ClockMode::kLockstep ? threadCpuSeconds() : 0.0;
  try {
    loop->spec.step(t);
  } catch (...) {
    std::lock_guard<std::mutex> lock(error_m_);
    if (!error_) error_ = std::current_exception();
    stop_.store(true);
  }
  if (mode_ == ClockMode::kLockstep) {
    const double cpu = threadCpuSeconds() - cpu0;
    std::lock_guard<std::mutex> lock(loop->stats_m);
    loop->stats.record(cpu, loop->period_ticks * tick_);
  }
}

void Executor::run(double duration_s) {
  requirePositive("duration_s", duration_s);
  stop_.store(false);
  quit_.store(false);
  error_ = nullptr;
  for (auto* c : channels_) c->setImmediate(mode_ == ClockMode::kRealTime);
  const auto wall0 = DeadlineTimer::Clock::now();
  if (mode_ == ClockMode::kLockstep)
    runLockstep(duration_s);
  else
    runRealTime(duration_s);
  wall_seconds_ = std::chrono::duration<double>(DeadlineTimer::Clock::now() - wall0).count();
  if (error_) std::rethrow_exception(error_);
}

void Executor::lockstepWorker(Loop* loop) {
  std::uint64_t seen = 0;
  for (;;) {
    double t;
    {
      std::unique_lock<std::mutex> lock(loop->m);
      loop->cv.wait(lock, [&] { return loop->released > seen || quit_.load(); });
      if (loop->released == seen) return;  // quit with nothing released
      seen = loop->released;
      t = loop->t;
    }
    callStep(loop, t);
    {
      std::lock_guard<std::mutex> lock(master_m_);
      if (loop->budget_ticks > 0)
        loop->in_flight = false;
      else
        --outstanding_;
    }
    master_cv_.notify_one();
  }
}

void Executor::runLockstep(double duration_s) {
  for (auto& l : loops_) l->thread = std::thread(&Executor::lockstepWorker, this, l.get());
  const std::int64_t ticks = static_cast<std::int64_t>(std::floor(duration_s / tick_ + 1e-9));
  auto due = [](const Loop& l, std::int64_t k) {
    return k >= l.phase_ticks && (k - l.phase_ticks) % l.period_ticks == 0;
  };
  for (std::int64_t k = 0; k <= ticks && !stop_.load(); ++k) {
    const double t = static_cast<double>(k) * tick_;
    // Overlapping steps whose budget ends now must be complete before this tick runs.
    {
      std::unique_lock<std::mutex> lock(master_m_);
      master_cv_.wait(lock, [&] {
        for (auto& l : loops_)
          if (l->in_flight && l->wait_tick <= k) return false;
        return true;
      });
    }
    int n_sync = 0, n_due = 0;
    for (auto& l : loops_)
      if (due(*l, k)) {
        ++n_due;
        if (l->budget_ticks == 0) ++n_sync;
      }
    if (n_due == 0) continue;
    {
      std::lock_guard<std::mutex> lock(master_m_);
      outstanding_ = n_sync;
      for (auto& l : loops_)
        if (due(*l, k) && l->budget_ticks > 0) {
          l->in_flight = true;
          l->wait_tick = k + l->budget_ticks;
        }
    }
    // Overlapping steps go to their threads; the synchronous ones run here, in loop order:
    // their outputs only become visible at the barrier, so the order does not matter, and a
    // thread hand-off per tick would cost more than most of these steps (tens of µs on a VM).
    for (auto& l : loops_) {
      if (!due(*l, k) || l->budget_ticks == 0) continue;
      {
        std::lock_guard<std::mutex> lock(l->m);
        l->t = t;
        ++l->released;
      }
      l->cv.notify_one();
    }
    for (auto& l : loops_)
      if (due(*l, k) && l->budget_ticks == 0) callStep(l.get(), t);
    {
      std::lock_guard<std::mutex> lock(master_m_);
      outstanding_ = 0;
    }
    for (auto* c : channels_) c->commit();
    sim_seconds_ = t;
  }
  // Let overlapping steps finish before the threads are told to quit.
  {
    std::unique_lock<std::mutex> lock(master_m_);
    master_cv_.wait(lock, [&] {
      for (auto& l : loops_)
        if (l->in_flight) return false;
      return true;
    });
  }
  quit_.store(true);
  for (auto& l : loops_) {
    {
      std::lock_guard<std::mutex> lock(l->m);
    }
    l->cv.notify_all();
    l->thread.join();
  }
}

void Executor::realTimeWorker(Loop* loop, DeadlineTimer::Clock::time_point t0, double duration_s) {
  const double period = static_cast<double>(loop->period_ticks) * tick_;
  const double phase = static_cast<double>(loop->phase_ticks) * tick_;
  DeadlineTimer timer(period);
  timer.start(t0 + std::chrono::duration_cast<DeadlineTimer::Clock::duration>(std::chrono::duration<double>(phase)));
  if (loop->spec.realtime_priority > 0) setThreadRealtimePriority(loop->spec.realtime_priority);
  for (std::uint64_t k = 0; !stop_.load(); ++k) {
    const double t = phase + static_cast<double>(k) * period;
    if (t > duration_s + 1e-9) break;
    const auto release = timer.waitForRelease(k);
    if (stop_.load()) break;
    callStep(loop, t);
    const double latency = std::chrono::duration<double>(DeadlineTimer::Clock::now() - release).count();
    std::lock_guard<std::mutex> lock(loop->stats_m);
    loop->stats.record(latency, period);
  }
}

void Executor::runRealTime(double duration_s) {
  const auto t0 = DeadlineTimer::Clock::now();
  for (auto& l : loops_) l->thread = std::thread(&Executor::realTimeWorker, this, l.get(), t0, duration_s);
  for (auto& l : loops_) l->thread.join();
  sim_seconds_ = std::min(duration_s, std::chrono::duration<double>(DeadlineTimer::Clock::now() - t0).count());
}

std::vector<LoopSummary> Executor::summaries() const {
  std::vector<LoopSummary> out;
  for (int i = 0; i < numLoops(); ++i) {
    const LoopStats ls = stats(i);
    LoopSummary l;
    l.name = loopName(i);
    l.rate_hz = loops_[static_cast<std::size_t>(i)]->spec.rate_hz;
    l.steps = ls.steps;
    l.deadline_misses = ls.deadline_misses;
    l.mean_latency_ms = 1e3 * ls.meanLatency();
    l.max_latency_ms = 1e3 * ls.max_latency_s;
    out.push_back(l);
  }
  return out;
}

}  // namespace dapcf
