// rcfd fuzz targets: every reader of outside input, as a function of raw bytes.
//
// A target hands its input to the reader the way a user's file or a publisher's message reaches
// it, and checks what the reader promises:
//   - bad input is refused with an exception whose message names the file (or the topic);
//   - what is accepted is consistent (sizes agree; a dataset reported clean holds finite values);
//   - a served command is finite and in [-1, 1].
// A broken promise throws rcfd_fuzz::Violation, which no target catches: libFuzzer (make fuzz)
// reports it as a crash with the input, the smoke test (test_fuzz_smoke, in make test) as a
// failure. Memory errors and undefined behaviour are the sanitizers' (make fuzz builds with ASan
// and UBSan).
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace rcfd_fuzz {

/// a reader broke a promise (see above)
struct Violation : std::logic_error {
  using std::logic_error::logic_error;
};

struct Target {
  const char* name;
  const char* description;
  void (*run)(const uint8_t* data, size_t size);
};

/// transition_bag, raw_log, bundle, config, joint_state
const std::vector<Target>& targets();
/// the target of that name; throws std::invalid_argument listing the names
const Target& target(const std::string& name);

}  // namespace rcfd_fuzz
