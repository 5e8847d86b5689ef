// Fuzz targets: the TSE CSV (also planned on) and the pings CSV (fuzz_targets.h).
#include <memory>
#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/model/input_error.h"
#include "src/planner/planner_options.h"
#include "src/planner/policy.h"
#include "src/planner/speed_planner.h"
#include "src/planner/tse_io.h"
#include "tests/fuzz/fuzz_targets.h"

namespace vsl::fuzz {
namespace {

// The shipped planner corridor (15 km, 3 lanes), without the staleness check.
const planner::PlannerOptions& Options() {
  static const planner::PlannerOptions o = [] {
    const io::Config c = io::Config::LoadFile(std::string(VSL_SOURCE_DIR) + "/configs/planner.toml",
                                              {"planner.max_snapshot_age_s=0"});
    return planner::ParsePlannerOptions(c);
  }();
  return o;
}

// A constant rho_b policy: the fuzz target exercises the planner, not LibTorch.
class ConstantPolicy : public planner::BufferPolicy {
 public:
  const std::vector<double>& obs_positions_m() const override { return pos_; }
  double rho_b_min() const override { return 0.05; }
  double rho_b_max() const override { return 0.3; }
  void Query(const float*, std::size_t batch, double* rho_b) override {
    for (std::size_t i = 0; i < batch; ++i) rho_b[i] = 0.2;
  }
  std::string Describe() const override { return "constant 0.2"; }

 private:
  std::vector<double> pos_ = {-2000.0, -1000.0, -500.0, 0.0, 500.0};
};

}  // namespace

int FuzzTseCsv(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    planner::TseReadResult r = planner::ParseTseCsv(text, "fuzz.csv", Options());
    if (r.snapshots.empty()) return 0;
    planner::SpeedPlanner sp(Options(), std::make_shared<ConstantPolicy>());
    for (std::size_t i = 0; i + 1 < r.snapshots.size(); ++i) sp.AddHistory(r.snapshots[i]);
    sp.Update(r.snapshots.back(), {}, r.snapshots.back().time_s);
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
