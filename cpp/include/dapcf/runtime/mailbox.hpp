#pragma once
// Channels between the runtime's loops (DESIGN §4.8). A Mailbox holds the latest value; a
// SampleQueue keeps every sample (IMU at 1 kHz read by a 500 Hz loop). Both are guarded by a
// mutex held only for a copy, and allocate nothing after construction.
//
// Visibility: in real time a write is visible at once. In lockstep the executor calls
// commit() on every channel at each tick barrier, so a value written during tick k is read
// from tick k+1 on, whatever order the loop threads ran in: runs are bit-reproducible.
#include <cstdint>
#include <mutex>

#include "dapcf/core/ring_buffer.hpp"

namespace dapcf {

class Committable {
 public:
  virtual ~Committable() = default;
  virtual void commit() = 0;
  virtual void setImmediate(bool immediate) = 0;
};

template <typename T>
class Mailbox final : public Committable {
 public:
  explicit Mailbox(const T& initial = T{}) : committed_(initial), pending_(initial) {}

  // Set-up only (before the loops run): the value read until the first write.
  void reset(const T& initial) {
    std::lock_guard<std::mutex> lock(m_);
    committed_ = pending_ = initial;
    has_pending_ = false;
    seq_ = 0;
  }

  void write(const T& v) {
    std::lock_guard<std::mutex> lock(m_);
    if (immediate_) {
      committed_ = v;
      ++seq_;
    } else {
      pending_ = v;
      has_pending_ = true;
    }
  }
  T read() const {
    std::lock_guard<std::mutex> lock(m_);
    return committed_;
  }
  // Value and its sequence number (0 = never written), to tell a new value from an old one.
  T read(std::uint64_t* seq) const {
    std::lock_guard<std::mutex> lock(m_);
    *seq = seq_;
    return committed_;
  }
  std::uint64_t sequence() const {
    std::lock_guard<std::mutex> lock(m_);
    return seq_;
  }
  void commit() override {
    std::lock_guard<std::mutex> lock(m_);
    if (has_pending_) {
      committed_ = pending_;
      has_pending_ = false;
      ++seq_;
    }
  }
  void setImmediate(bool immediate) override {
    std::lock_guard<std::mutex> lock(m_);
    immediate_ = immediate;
  }

 private:
  mutable std::mutex m_;
  T committed_;
  T pending_;
  bool has_pending_ = false;
  bool immediate_ = true;
  std::uint64_t seq_ = 0;
};

template <typename T>
class SampleQueue final : public Committable {
 public:
  explicit SampleQueue(std::size_t capacity) : committed_(capacity), pending_(capacity) {}

  // Returns false when the reader fell behind and the oldest sample was dropped.
  bool push(const T& v) {
    std::lock_guard<std::mutex> lock(m_);
    const bool kept = immediate_ ? committed_.push(v) : pending_.push(v);
    if (!kept) ++dropped_;
    return kept;
  }
  // Calls f(sample) for every committed sample, oldest first, and empties the queue.
  template <typename F>
  std::size_t drain(F&& f) {
    std::lock_guard<std::mutex> lock(m_);
    const std::size_t n = committed_.size();
    for (std::size_t i = 0; i < n; ++i) f(committed_[i]);
    committed_.clear();
    return n;
  }
  void commit() override {
    std::lock_guard<std::mutex> lock(m_);
    for (std::size_t i = 0; i < pending_.size(); ++i)
      if (!committed_.push(pending_[i])) ++dropped_;
    pending_.clear();
  }
  void setImmediate(bool immediate) override {
    std::lock_guard<std::mutex> lock(m_);
    immediate_ = immediate;
  }
  std::uint64_t dropped() const {
    std::lock_guard<std::mutex> lock(m_);
    return dropped_;
  }

 private:
  mutable std::mutex m_;
  RingBuffer<T> committed_;
  RingBuffer<T> pending_;
  bool immediate_ = true;
  std::uint64_t dropped_ = 0;
};

}  // namespace dapcf
