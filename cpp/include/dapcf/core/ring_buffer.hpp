#pragma once
// Fixed-capacity FIFO for real-time paths: storage allocated once at construction, push and
// pop never allocate. Used for sensor latency queues.
#include <cstddef>
#include <vector>

#include "dapcf/core/error.hpp"

namespace dapcf {

template <typename T>
class RingBuffer {
 public:
  explicit RingBuffer(std::size_t capacity = 1) : data_(capacity > 0 ? capacity : 1) {}

  void clear() noexcept { head_ = size_ = 0; }
  std::size_t size() const noexcept { return size_; }
  std::size_t capacity() const noexcept { return data_.size(); }
  bool empty() const noexcept { return size_ == 0; }
  bool full() const noexcept { return size_ == data_.size(); }

  // Drops the oldest element when full and returns false in that case.
  bool push(const T& v) noexcept {
    bool kept = true;
    if (full()) {
      pop();
      kept = false;
    }
    data_[(head_ + size_) % data_.size()] = v;
    ++size_;
    return kept;
  }
  const T& front() const noexcept { return data_[head_]; }
  const T& back() const noexcept { return data_[(head_ + size_ - 1) % data_.size()]; }
  const T& operator[](std::size_t i) const noexcept { return data_[(head_ + i) % data_.size()]; }
  void pop() noexcept {
    if (size_ == 0) return;
    head_ = (head_ + 1) % data_.size();
    --size_;
  }

 private:
  std::vector<T> data_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
};

}  // namespace dapcf
