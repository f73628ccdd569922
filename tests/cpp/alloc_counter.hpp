#pragma once
// Counts heap allocations so tests can prove that a real-time step allocates nothing.
// Include in exactly one translation unit of a test executable (each test file is its own).
#include <atomic>
#include <cstdlib>
#include <new>

namespace dapcf::testing {
inline std::atomic<long> g_allocations{0};
inline long allocationCount() { return g_allocations.load(); }
}  // namespace dapcf::testing

void* operator new(std::size_t n) {
  ++dapcf::testing::g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  ++dapcf::testing::g_allocations;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
