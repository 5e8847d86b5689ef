// Fuzz targets: the TSE CSV (also planned on) and the pings CSV (fuzz_targets.h).
#include <memory>
#include <string>
#include <vector>

#include "src/control/buffer_policy.h"
#include "src/control/control_options.h"
#include "src/control/pipeline.h"
#include "src/io/config.h"
#include "src/planner/tse_io.h"
#include "src/util/input_error.h"
#include "tests/fuzz/fuzz_targets.h"

namespace vsl::fuzz {
namespace {

// The shipped planner corridor (15 km, 3 lanes), without the staleness check.
const control::ControlOptions& Options() {
  static const control::ControlOptions o = [] {
    const io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml",
                                              {"planner.max_snapshot_age_s=0"});
    return control::ParseControlOptions(c);
  }();
  return o;
}

}  // namespace

int FuzzTseCsv(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    planner::TseReadResult r = planner::ParseTseCsv(text, "fuzz.csv", Options());
    if (r.snapshots.empty()) return 0;
    // A constant rho_b policy: the fuzz target exercises the pipeline, not LibTorch.
    control::ConstantPolicy policy(0.2, {-2000.0, -1000.0, -500.0, 0.0, 500.0});
    control::ControlPipeline sp(Options(), control::TargetMode::kDesign, policy.obs_positions_m());
    for (std::size_t i = 0; i + 1 < r.snapshots.size(); ++i) sp.AddHistory(r.snapshots[i]);
    sp.Update(r.snapshots.back(), {}, r.snapshots.back().time_s, &policy);
  } catch (const InputError&) {
  }
  return 0;
}

int FuzzPingsCsv(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    planner::ParsePingsCsv(text, "fuzz_pings.csv", Options());
  } catch (const InputError&) {
  }
  return 0;
}

}  // namespace vsl::fuzz

#if defined(VSL_LIBFUZZER_TARGET_TSE)
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return vsl::fuzz::FuzzTseCsv(data, size);
}
#elif defined(VSL_LIBFUZZER_TARGET_PINGS)
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return vsl::fuzz::FuzzPingsCsv(data, size);
}
#endif
