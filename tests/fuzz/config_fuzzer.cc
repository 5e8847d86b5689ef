// Fuzz target: TOML configs with --set overrides (fuzz_targets.h).
#include <string>
#include <vector>

#include "envs/env_factory.h"
#include "src/control/control_options.h"
#include "src/io/config.h"
#include "src/util/input_error.h"
#include "tests/fuzz/fuzz_targets.h"

namespace vsl::fuzz {

int FuzzConfig(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string> sets;
  const size_t sep = text.find("\n---\n");
  if (sep != std::string::npos) {
    std::string rest = text.substr(sep + 5);
    text.resize(sep + 1);
    size_t pos = 0;
    while (pos <= rest.size() && sets.size() < 16) {
      const size_t nl = rest.find('\n', pos);
      const std::string line = rest.substr(pos, nl == std::string::npos ? nl : nl - pos);
      if (!line.empty()) sets.push_back(line);
      if (nl == std::string::npos) break;
      pos = nl + 1;
    }
  }
  try {
    const io::Config env = io::Config::FromString(text, "fuzz.toml", sets);
    envs::ParseEnvConfig(env.root());
  } catch (const InputError&) {
  }
  try {
    const io::Config plan = io::Config::FromString(text, "fuzz.toml", sets);
    control::ParseControlOptions(plan);
  } catch (const InputError&) {
  }
  return 0;
}

}  // namespace vsl::fuzz

#if defined(VSL_LIBFUZZER_TARGET_CONFIG)
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return vsl::fuzz::FuzzConfig(data, size);
}
#endif
