// rcfd_core (private): what the OS saves of the vector state, for the kernels' feature checks.
#pragma once

#include <cpuid.h>

namespace rcfd::cpu_detail {

// OSXSAVE is set and XCR0 has every bit of `mask` (0x6: SSE and AVX state; 0xE6: also the
// opmask registers and both halves of the 512-bit registers)
inline bool os_saves(unsigned mask) {
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & (1u << 27))) return false;  // OSXSAVE
  unsigned lo = 0, hi = 0;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (lo & mask) == mask;
}

}  // namespace rcfd::cpu_detail
