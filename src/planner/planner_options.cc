#include "src/planner/planner_options.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <sstream>

#include "src/io/csv.h"
#include "src/io/design_config.h"
#include "src/model/input_error.h"

namespace vsl::planner {
namespace {

[[noreturn]] void Bad(const char* key, double value, const char* rule) {
  throw InputError(std::string("planner.") + key + " must be " + rule + ", got " + FormatValue(value));
}

bool Positive(double v) { return std::isfinite(v) && v > 0.0; }

// Validate() of a design options struct, re-thrown with the config file name in front
// (the structs name the key, the config names the file).
template <typename F>
void WithSource(const io::Config& config, F f) {
  try {
    f();
  } catch (const InputError& e) {
    throw InputError(config.source_name() + ": " + e.what());
  }
}

// [fd] calibration from a CSV of (density, speed) or (density, flow) samples.
design::GreenshieldsFd Calibrate(const io::ConfigTable& fd, const io::Config& config) {
  std::filesystem::path p = fd.GetString("calibration_csv");
  if (p.is_relative()) {
    const std::filesystem::path dir =
        std::filesystem::path(config.source_name()).parent_path();
    p = dir / p;
  }
  const std::string fit = fd.GetString("calibration_fit", "speed");
  if (fit != "speed" && fit != "flow")
    fd.Fail("calibration_fit", "expected \"speed\" or \"flow\", got \"" + fit + "\"");
  const std::string second = fit == "speed" ? "speed_mps" : "flow_veh_per_s";
  const io::CsvDocument doc = io::CsvDocument::Load(p.string(), {"density_veh_per_m", second});
  std::vector<double> rho(doc.rows()), y(doc.rows());
  for (std::size_t r = 0; r < doc.rows(); ++r) {
    rho[r] = doc.Double(r, 0);
    y[r] = doc.Double(r, 1);
    if (!std::isfinite(rho[r]) || rho[r] < 0.0) doc.Fail(r, 0, "must be finite and >= 0");
    if (!std::isfinite(y[r]) || y[r] < 0.0) doc.Fail(r, 1, "must be finite and >= 0");
  }
  try {
    const design::FdFit f = fit == "speed" ? design::FitGreenshieldsFromSpeed(rho, y)
                                           : design::FitGreenshieldsFromFlow(rho, y);
    return f.fd;
  } catch (const InputError& e) {
    fd.Fail("calibration_csv", p.string() + ": " + e.what());
  }
}

}  // namespace

void PlannerOptions::Validate() const {
  if (!std::isfinite(start_m)) Bad("start_m", start_m, "finite");
  if (!(std::isfinite(end_m) && end_m > start_m)) Bad("end_m", end_m, "finite and > start_m");
  if (!Positive(grid_step_m) || grid_step_m > length_m())
    Bad("grid_step_m", grid_step_m, "finite, > 0 and <= end_m - start_m");
  if (length_m() / grid_step_m > 1e6)
    Bad("grid_step_m", grid_step_m, "large enough for at most 1e6 grid intervals");
  if (lane_nums.empty()) throw InputError("planner.lane_nums must name at least one lane");
  std::set<int> seen;
  for (int l : lane_nums) {
    if (l < 0) Bad("lane_nums", l, "made of non-negative integers");
    if (!seen.insert(l).second) Bad("lane_nums", l, "made of distinct labels (duplicate)");
  }
  if (!Positive(fusion_cell_m) || fusion_cell_m > length_m())
    Bad("fusion_cell_m", fusion_cell_m, "finite, > 0 and <= end_m - start_m");
  if (length_m() / fusion_cell_m > 1e6)
    Bad("fusion_cell_m", fusion_cell_m, "large enough for at most 1e6 cells");
  if (!Positive(fusion_window_s)) Bad("fusion_window_s", fusion_window_s, "finite and > 0");
  if (!(std::isfinite(max_snapshot_age_s) && max_snapshot_age_s >= 0.0))
    Bad("max_snapshot_age_s", max_snapshot_age_s, "finite and >= 0 (0 disables)");
  if (!Positive(max_speed_mps)) Bad("max_speed_mps", max_speed_mps, "finite and > 0");
  smoothing.Validate("smoothing");
  design.Validate("buffer");
  bottleneck.Validate("bottleneck");
  mpc.Validate("mpc");
}

std::vector<double> PlannerOptions::Grid() const {
  std::vector<double> x;
  const double n = std::floor(length_m() / grid_step_m + 1e-9);
  const std::size_t count = static_cast<std::size_t>(n) + 1;
  x.reserve(count + 1);
  for (std::size_t i = 0; i < count; ++i) x.push_back(start_m + grid_step_m * i);
  // The last point is end_m itself: snap a rounding-level overshoot, append a short piece.
  if (end_m - x.back() > 1e-6 * grid_step_m) {
    x.push_back(end_m);
  } else {
    x.back() = end_m;
  }
  return x;
}

PlannerOptions ParsePlannerOptions(const io::Config& config) {
  PlannerOptions o;
  const io::ConfigTable root = config.root();
  std::optional<io::ConfigTable> pt = root.GetTable("planner");
  if (!pt) root.Fail("planner", "missing required table [planner]");
  const io::ConfigTable& p = *pt;
  o.start_m = p.GetDouble("start_m", o.start_m);
  o.end_m = p.GetDouble("end_m", o.end_m);
  if (!(o.end_m > o.start_m))
    p.Fail("end_m", "value " + FormatValue(o.end_m) + " must be greater than start_m = " +
                        FormatValue(o.start_m));
  o.grid_step_m = p.CheckRangeOpen("grid_step_m", p.GetDouble("grid_step_m", o.grid_step_m),
                                   0.0, o.end_m - o.start_m + 1e-9);
  // lanes (a count) and lane_nums (labels) must agree; either alone is enough.
  const bool has_lanes = p.Has("lanes"), has_nums = p.Has("lane_nums");
  int64_t lanes = has_lanes ? p.GetInt("lanes") : static_cast<int64_t>(o.lane_nums.size());
  if (lanes < 1 || lanes > 64) p.Fail("lanes", "value " + FormatValue(lanes) + " out of range [1, 64]");
  if (has_nums) {
    const std::vector<double> nums = p.GetDoubleArray("lane_nums");
    o.lane_nums.clear();
    std::set<int> seen;
    for (double d : nums) {
      if (!(d == std::floor(d) && d >= 0.0 && d < 1e6))
        p.Fail("lane_nums", "labels must be non-negative integers, got " + FormatValue(d));
      if (!seen.insert(static_cast<int>(d)).second)
        p.Fail("lane_nums", "duplicate label " + FormatValue(d));
      o.lane_nums.push_back(static_cast<int>(d));
    }
    if (has_lanes && static_cast<int64_t>(o.lane_nums.size()) != lanes)
      p.Fail("lane_nums", "has " + std::to_string(o.lane_nums.size()) +
                              " labels but lanes = " + std::to_string(lanes));
    if (o.lane_nums.empty()) p.Fail("lane_nums", "must name at least one lane");
  } else {
    o.lane_nums.clear();
    for (int64_t i = 1; i <= lanes; ++i) o.lane_nums.push_back(static_cast<int>(i));
  }
  o.fusion_cell_m = p.CheckRangeOpen(
      "fusion_cell_m", p.GetDouble("fusion_cell_m", o.fusion_cell_m), 0.0,
      o.end_m - o.start_m + 1e-9);
  o.fusion_window_s =
      p.CheckRangeOpen("fusion_window_s", p.GetDouble("fusion_window_s", o.fusion_window_s),
                       0.0, 1e9);
  o.max_snapshot_age_s = p.CheckRange(
      "max_snapshot_age_s", p.GetDouble("max_snapshot_age_s", o.max_snapshot_age_s), 0.0, 1e12);
  o.max_speed_mps =
      p.CheckRangeOpen("max_speed_mps", p.GetDouble("max_speed_mps", o.max_speed_mps), 0.0, 1e4);

  if (auto s = root.GetTable("smoothing")) {
    if (s->Has("kernel")) {
      try {
        o.smoothing.kernel = design::ParseKernel(s->GetString("kernel"), s->Path("kernel"));
      } catch (const InputError& e) {
        throw InputError(s->Where("kernel") + ": " + e.what());
      }
    }
    o.smoothing.window_m = s->GetDouble("window_m", o.smoothing.window_m);
    o.smoothing.sigma_m = s->GetDouble("sigma_m", o.smoothing.sigma_m);
  }
  if (auto f = root.GetTable("fd")) {
    if (f->Has("calibration_csv")) {
      for (const char* k : {"gamma_mps", "rho_max_veh_per_m"})
        if (f->Has(k))
          f->Fail(k, "not allowed together with calibration_csv (the fit sets it)");
      o.design.fd = Calibrate(*f, config);
    } else {
      if (f->Has("calibration_fit"))
        f->Fail("calibration_fit", "only allowed together with calibration_csv");
      o.design.fd.gamma_mps = f->GetDouble("gamma_mps", o.design.fd.gamma_mps);
      o.design.fd.rho_max_veh_per_m =
          f->GetDouble("rho_max_veh_per_m", o.design.fd.rho_max_veh_per_m);
    }
  }
  if (auto b = root.GetTable("buffer")) {
    auto& d = o.design;
    vsl::io::ParseDesignKeys(*b, &d);
    d.alpha = b->GetDouble("alpha", d.alpha);  // the AVs' alpha (the env takes av.alpha)
    auto gap = [&](const char* key, int def) {
      const int64_t g = b->GetInt(key, def);
      if (g < 0 || g > 2) b->Fail(key, "value " + FormatValue(g) + " must be 0, 1 or 2");
      return static_cast<int>(g);
    };
    d.gap_in_buffer = gap("gap_in_buffer", d.gap_in_buffer);
    d.gap_in_deceleration = gap("gap_in_deceleration", d.gap_in_deceleration);
    d.gap_elsewhere = gap("gap_elsewhere", d.gap_elsewhere);
  }
  if (auto b = root.GetTable("bottleneck")) {
    auto& f = o.bottleneck;
    f.congested_speed_mps = b->GetDouble("congested_speed_mps", f.congested_speed_mps);
    f.min_speed_drop_mps = b->GetDouble("min_speed_drop_mps", f.min_speed_drop_mps);
    const int64_t k = b->GetInt("persistence_updates", f.persistence_updates);
    if (k < 2 || k > 1000) b->Fail("persistence_updates", "value " + FormatValue(k) + " out of range [2, 1000]");
    f.persistence_updates = static_cast<int>(k);
    f.standing_tolerance_m = b->GetDouble("standing_tolerance_m", f.standing_tolerance_m);
    f.max_match_distance_m = b->GetDouble("max_match_distance_m", f.max_match_distance_m);
    f.min_shock_speed_mps = b->GetDouble("min_shock_speed_mps", f.min_shock_speed_mps);
    f.shock_residual_tolerance_m =
        b->GetDouble("shock_residual_tolerance_m", f.shock_residual_tolerance_m);
  }
  if (auto m = root.GetTable("mpc")) vsl::io::ParseMpcKeys(*m, &o.mpc);
  WithSource(config, [&] { o.Validate(); });
  return o;
}

}  // namespace vsl::planner
