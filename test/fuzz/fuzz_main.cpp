// libFuzzer's entry for one fuzz target (RCFD_FUZZ_TARGET, set per binary by CMakeLists.txt). A
// broken promise (rcfd_fuzz::Violation) leaves the target uncaught and aborts with its message:
// libFuzzer keeps the input as a crash.
#include "fuzz_targets.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const rcfd_fuzz::Target& t = rcfd_fuzz::target(RCFD_FUZZ_TARGET);
  t.run(data, size);
  return 0;
}
