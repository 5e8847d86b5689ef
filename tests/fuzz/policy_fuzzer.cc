// Fuzz target: the TorchScript policy loader and its contract checks (fuzz_targets.h).
#include <unistd.h>

#include <cstdio>
#include <string>

#include "src/planner/policy.h"
#include "src/util/input_error.h"
#include "tests/fuzz/fuzz_targets.h"

namespace vsl::fuzz {

int FuzzPolicy(const uint8_t* data, size_t size) {
  // TorchPolicy::Load takes a path (as `vsl plan --policy` does): one file per process.
  static const std::string path = "/tmp/vsl_fuzz_policy_" + std::to_string(::getpid()) + ".pt";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) return 0;
  if (size > 0) std::fwrite(data, 1, size, f);
  std::fclose(f);
  try {
    planner::TorchPolicy::Load(path);
  } catch (const InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}

}  // namespace vsl::fuzz

#if defined(VSL_LIBFUZZER_TARGET_POLICY)
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return vsl::fuzz::FuzzPolicy(data, size);
}
#endif
