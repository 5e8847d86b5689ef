#include "src/control/control_options.h"

#include <cmath>
#include <filesystem>
#include <set>

#include "src/io/csv.h"
#include "src/io/scenario_config.h"
#include "src/util/input_error.h"

namespace vsl::control {
namespace {

bool Positive(double v) { return std::isfinite(v) && v > 0.0; }

// [fd] calibration from a CSV of (density, speed) or (density, flow) samples.
design::GreenshieldsFd Calibrate(const io::ConfigTable& fd, const io::Config& config) {
  std::filesystem::path p = fd.GetString("calibration_csv");
  if (p.is_relative()) {
    const std::filesystem::path dir = std::filesystem::path(config.source_name()).parent_path();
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

int Gap(const io::ConfigTable& b, const char* key, int def) {
  const int64_t g = b.GetInt(key, def);
  if (g < 0 || g > 2)
    b.Fail(key, "value " + FormatValue(static_cast<double>(g)) + " must be 0, 1 or 2");
  return static_cast<int>(g);
}

void ParsePlannerTable(const io::ConfigTable& p, CorridorKeys corridor, ControlOptions* o) {
  if (corridor == CorridorKeys::kForbidden) {
    for (const char* k : {"start_m", "end_m", "grid_step_m", "lanes", "lane_nums"})
      if (p.Has(k))
        p.Fail(k,
               "not allowed in an environment config: the corridor is the road "
               "([road] length_m) and the grid is control.grid_step_m, one lane");
  } else {
    o->start_m = p.GetDouble("start_m", o->start_m);
    o->end_m = p.GetDouble("end_m", o->end_m);
    if (!(o->end_m > o->start_m))
      p.Fail("end_m", "value " + FormatValue(o->end_m) +
                          " must be greater than start_m = " + FormatValue(o->start_m));
    o->grid_step_m = p.CheckRangeOpen("grid_step_m", p.GetDouble("grid_step_m", o->grid_step_m),
                                      0.0, o->end_m - o->start_m + 1e-9);
    // lanes (a count) and lane_nums (labels) must agree; either alone is enough.
    const bool has_lanes = p.Has("lanes"), has_nums = p.Has("lane_nums");
    const int64_t lanes = has_lanes ? p.GetInt("lanes") : static_cast<int64_t>(o->lane_nums.size());
    if (lanes < 1 || lanes > 64)
      p.Fail("lanes", "value " + FormatValue(static_cast<double>(lanes)) + " out of range [1, 64]");
    if (has_nums) {
      const std::vector<double> nums = p.GetDoubleArray("lane_nums");
      o->lane_nums.clear();
      std::set<int> seen;
      for (double d : nums) {
        if (!(d == std::floor(d) && d >= 0.0 && d < 1e6))
          p.Fail("lane_nums", "labels must be non-negative integers, got " + FormatValue(d));
        if (!seen.insert(static_cast<int>(d)).second)
          p.Fail("lane_nums", "duplicate label " + FormatValue(d));
        o->lane_nums.push_back(static_cast<int>(d));
      }
      if (has_lanes && static_cast<int64_t>(o->lane_nums.size()) != lanes)
        p.Fail("lane_nums", "has " + std::to_string(o->lane_nums.size()) +
                                " labels but lanes = " + std::to_string(lanes));
      if (o->lane_nums.empty()) p.Fail("lane_nums", "must name at least one lane");
    } else {
      o->lane_nums.clear();
      for (int64_t i = 1; i <= lanes; ++i) o->lane_nums.push_back(static_cast<int>(i));
    }
  }
  o->fusion_cell_m = p.GetDouble("fusion_cell_m", o->fusion_cell_m);
  o->fusion_window_s = p.GetDouble("fusion_window_s", o->fusion_window_s);
  o->max_snapshot_age_s = p.GetDouble("max_snapshot_age_s", o->max_snapshot_age_s);
  o->max_speed_mps = p.GetDouble("max_speed_mps", o->max_speed_mps);
  o->max_gap_m = p.GetDouble("max_gap_m", o->max_gap_m);
  o->density_channel = p.GetBool("density_channel", o->density_channel);
  o->vehicle_length_m = p.GetDouble("vehicle_length_m", o->vehicle_length_m);
  o->lanes_per_profile = p.GetDouble("lanes_per_profile", o->lanes_per_profile);
  o->count_penetration = p.GetDouble("count_penetration", o->count_penetration);
}

}  // namespace

const char* IdentifyOnName(IdentifyOn i) { return i == IdentifyOn::kFused ? "fused" : "segments"; }

void LocateOptions::Validate(const std::string& prefix) const {
  for (std::size_t k = 0; k < known_m.size(); ++k) {
    if (!std::isfinite(known_m[k])) FailOption(prefix, "known_m", known_m[k], "finite");
    if (k > 0 && !(known_m[k] > known_m[k - 1]))
      FailOption(prefix, "known_m", known_m[k],
                 "strictly increasing (element " + std::to_string(k) + ", previous " +
                     FormatValue(known_m[k - 1]) + ")");
  }
  if (!(std::isfinite(known_match_m) && known_match_m >= 0.0))
    FailOption(prefix, "known_match_m", known_match_m, "finite and >= 0");
  if (!(std::isfinite(frontier_spacing_m) && frontier_spacing_m >= 0.0))
    FailOption(prefix, "frontier_spacing_m", frontier_spacing_m, "finite and >= 0 (0: the knots)");
}

void ControlOptions::Validate() const {
  const std::string p = "planner";
  if (!std::isfinite(start_m)) FailOption(p, "start_m", start_m, "finite");
  if (!(std::isfinite(end_m) && end_m > start_m))
    FailOption(p, "end_m", end_m, "finite and > start_m");
  if (!Positive(grid_step_m) || grid_step_m > length_m())
    FailOption(p, "grid_step_m", grid_step_m, "finite, > 0 and <= end_m - start_m");
  if (length_m() / grid_step_m > 1e6)
    FailOption(p, "grid_step_m", grid_step_m, "large enough for at most 1e6 grid intervals");
  if (lane_nums.empty()) throw KeyError("planner.lane_nums", "must name at least one lane");
  std::set<int> seen;
  for (int l : lane_nums) {
    if (l < 0) FailOption(p, "lane_nums", l, "made of non-negative integers");
    if (!seen.insert(l).second)
      FailOption(p, "lane_nums", l, "made of distinct labels (duplicate)");
  }
  if (!Positive(fusion_cell_m) || fusion_cell_m > length_m())
    FailOption(p, "fusion_cell_m", fusion_cell_m, "finite, > 0 and <= end_m - start_m");
  if (length_m() / fusion_cell_m > 1e6)
    FailOption(p, "fusion_cell_m", fusion_cell_m, "large enough for at most 1e6 cells");
  if (!Positive(fusion_window_s))
    FailOption(p, "fusion_window_s", fusion_window_s, "finite and > 0");
  if (!(std::isfinite(max_snapshot_age_s) && max_snapshot_age_s >= 0.0))
    FailOption(p, "max_snapshot_age_s", max_snapshot_age_s, "finite and >= 0 (0 disables)");
  if (!Positive(max_speed_mps)) FailOption(p, "max_speed_mps", max_speed_mps, "finite and > 0");
  if (!Positive(max_gap_m)) FailOption(p, "max_gap_m", max_gap_m, "finite and > 0");
  if (!Positive(vehicle_length_m) || vehicle_length_m > 30.0)
    FailOption(p, "vehicle_length_m", vehicle_length_m, "finite, > 0 and <= 30");
  if (!Positive(lanes_per_profile) || lanes_per_profile > 16.0)
    FailOption(p, "lanes_per_profile", lanes_per_profile, "finite, > 0 and <= 16");
  if (!(std::isfinite(count_penetration) && count_penetration >= 0.0 && count_penetration <= 1.0))
    FailOption(p, "count_penetration", count_penetration, "in [0, 1] (0: off)");
  if (count_penetration > 0.0 && !density_channel)
    FailOption(p, "count_penetration", count_penetration,
               "0 without planner.density_channel = true (the counts are a density source)");
  smoothing.Validate("smoothing");
  design.Validate("buffer");
  bottleneck.Validate("bottleneck");
  locate.Validate("bottleneck");
  if (locate.frontier_spacing_m > length_m())
    FailOption("bottleneck", "frontier_spacing_m", locate.frontier_spacing_m,
               "at most the corridor length planner.end_m - planner.start_m");
  mpc.Validate("mpc");
}

std::vector<double> ControlOptions::Grid() const {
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

void ParseDesignKeys(const io::ConfigTable& t, design::DesignOptions* d) {
  const std::string mode = t.GetString("mode", design::BufferModeName(d->mode));
  if (mode == "paper") {
    d->mode = design::BufferMode::kPaper;
  } else if (mode == "preventive") {
    d->mode = design::BufferMode::kPreventive;
  } else {
    t.Fail("mode", "unknown value \"" + mode + "\" (expected one of \"paper\", \"preventive\")");
  }
  d->queue_density_veh_per_m = t.GetDouble("queue_density_veh_per_m", d->queue_density_veh_per_m);
  d->decel_mps2 = t.GetDouble("decel_mps2", d->decel_mps2);
  d->max_buffer_length_m = t.GetDouble("max_buffer_length_m", d->max_buffer_length_m);
  d->min_target_speed_mps = t.GetDouble("min_target_speed_mps", d->min_target_speed_mps);
  d->solver_tolerance_m = t.GetDouble("solver_tolerance_m", d->solver_tolerance_m);
  d->metered_capacity_veh_per_s =
      t.GetDouble("metered_capacity_veh_per_s", d->metered_capacity_veh_per_s);
  d->law.alpha = t.GetDouble("alpha", d->law.alpha);
  d->law.car_following =
      io::ParseAvLaw(t, "av_law",
                     d->law.car_following ? model::AvLaw::kCarFollowing : model::AvLaw::kAlpha) ==
      model::AvLaw::kCarFollowing;
  d->release_before_m = t.GetDouble("release_before_m", d->release_before_m);
  d->switch_on_s = t.GetDouble("switch_on_s", d->switch_on_s);
  d->law.jam_spacing_m = t.GetDouble("jam_spacing_m", d->law.jam_spacing_m);
  d->law.time_headway_s = t.GetDouble("time_headway_s", d->law.time_headway_s);
  d->release_margin = t.GetDouble("release_margin", d->release_margin);
  d->min_excess_veh = t.GetDouble("min_excess_veh", d->min_excess_veh);
  d->hold_time_s = t.GetDouble("hold_time_s", d->hold_time_s);
  d->lookahead_m = t.GetDouble("lookahead_m", d->lookahead_m);
  d->gap_in_buffer = Gap(t, "gap_in_buffer", d->gap_in_buffer);
  d->gap_in_deceleration = Gap(t, "gap_in_deceleration", d->gap_in_deceleration);
  d->gap_elsewhere = Gap(t, "gap_elsewhere", d->gap_elsewhere);
}

void ParseMpcKeys(const io::ConfigTable& m, MpcOptions* o) {
  MpcOptions& c = *o;
  c.d_max_m = m.GetDouble("d_max_m", c.d_max_m);
  c.v_min_mps = m.GetDouble("v_min_mps", c.v_min_mps);
  c.v_max_mps = m.GetDouble("v_max_mps", c.v_max_mps);
  c.horizon_m = m.GetDouble("horizon_m", c.horizon_m);
  c.time_step_s = m.GetDouble("time_step_s", c.time_step_s);
  c.eta_min_speed_mps = m.GetDouble("eta_min_speed_mps", c.eta_min_speed_mps);
  const int64_t it = m.GetInt("max_iterations", c.max_iterations);
  if (it < 1 || it > 100000)
    m.Fail("max_iterations",
           "must be an integer in [1, 100000], got " + FormatValue(static_cast<double>(it)));
  c.max_iterations = static_cast<int>(it);
  c.tolerance = m.GetDouble("tolerance", c.tolerance);
}

void ParseFrontierKeys(const io::ConfigTable& b, design::FrontierOptions* f,
                       LocateOptions* locate) {
  f->congested_speed_mps = b.GetDouble("congested_speed_mps", f->congested_speed_mps);
  f->min_speed_drop_mps = b.GetDouble("min_speed_drop_mps", f->min_speed_drop_mps);
  const int64_t k = b.GetInt("persistence_updates", f->persistence_updates);
  if (k < 2 || k > 1000)
    b.Fail("persistence_updates",
           "value " + FormatValue(static_cast<double>(k)) + " out of range [2, 1000]");
  f->persistence_updates = static_cast<int>(k);
  f->standing_tolerance_m = b.GetDouble("standing_tolerance_m", f->standing_tolerance_m);
  f->max_match_distance_m = b.GetDouble("max_match_distance_m", f->max_match_distance_m);
  f->min_shock_speed_mps = b.GetDouble("min_shock_speed_mps", f->min_shock_speed_mps);
  f->shock_residual_tolerance_m =
      b.GetDouble("shock_residual_tolerance_m", f->shock_residual_tolerance_m);
  locate->known_m = b.GetDoubleArray("known_m", locate->known_m);
  locate->identify = b.GetBool("identify", locate->identify);
  locate->known_match_m = b.GetDouble("known_match_m", locate->known_match_m);
  locate->frontier_spacing_m = b.GetDouble("frontier_spacing_m", locate->frontier_spacing_m);
  const std::string on = b.GetString("identify_on", IdentifyOnName(locate->identify_on));
  if (on == "segments") {
    locate->identify_on = IdentifyOn::kSegments;
  } else if (on == "fused") {
    locate->identify_on = IdentifyOn::kFused;
  } else {
    b.Fail("identify_on", "unknown value \"" + on + "\" (expected \"segments\" or \"fused\")");
  }
}

void ParseKernelKeys(const io::ConfigTable& s, design::KernelOptions* k) {
  if (s.Has("kernel")) {
    try {
      k->kernel = design::ParseKernel(s.GetString("kernel"), s.Path("kernel"));
    } catch (const InputError& e) {
      throw InputError(s.Where("kernel") + ": " + e.what());
    }
  }
  k->window_m = s.GetDouble("window_m", k->window_m);
  k->sigma_m = s.GetDouble("sigma_m", k->sigma_m);
}

double ParseDroppedDischarge(const io::Config& config, const design::DesignOptions& design) {
  const auto analysis = config.root().GetTable("analysis");
  if (!analysis)
    config.root().Fail("analysis",
                       "missing required table [analysis] (dropped_discharge_veh_per_s: the "
                       "zone's discharge once broken down, as `vsl calibrate` measures it)");
  const double q_drop = analysis->CheckRangeOpen(
      "dropped_discharge_veh_per_s", analysis->GetDouble("dropped_discharge_veh_per_s"), 0.0, 1e3);
  if (q_drop > design.metered_capacity_veh_per_s)
    analysis->Fail("dropped_discharge_veh_per_s",
                   "the dropped discharge " + std::to_string(q_drop) +
                       " veh/s exceeds buffer.metered_capacity_veh_per_s " +
                       std::to_string(design.metered_capacity_veh_per_s));
  return q_drop;
}

void ParseGuardKeys(const io::ConfigTable& g, GuardOptions* o) {
  o->enabled = g.GetBool("enabled", o->enabled);
}

void ParseControlOptions(const io::Config& config, CorridorKeys corridor, ControlOptions* o,
                         bool validate) {
  const io::ConfigTable root = config.root();
  std::optional<io::ConfigTable> pt = root.GetTable("planner");
  if (!pt && corridor == CorridorKeys::kRequired)
    root.Fail("planner", "missing required table [planner]");
  if (pt) ParsePlannerTable(*pt, corridor, o);
  if (auto s = root.GetTable("smoothing")) ParseKernelKeys(*s, &o->smoothing);
  if (auto f = root.GetTable("fd")) {
    if (f->Has("calibration_csv")) {
      for (const char* k : {"gamma_mps", "rho_max_veh_per_m"})
        if (f->Has(k)) f->Fail(k, "not allowed together with calibration_csv (the fit sets it)");
      o->design.fd = Calibrate(*f, config);
    } else {
      if (f->Has("calibration_fit"))
        f->Fail("calibration_fit", "only allowed together with calibration_csv");
      o->design.fd.gamma_mps = f->GetDouble("gamma_mps", o->design.fd.gamma_mps);
      o->design.fd.rho_max_veh_per_m =
          f->GetDouble("rho_max_veh_per_m", o->design.fd.rho_max_veh_per_m);
    }
  }
  if (auto b = root.GetTable("buffer")) ParseDesignKeys(*b, &o->design);
  if (auto b = root.GetTable("bottleneck")) ParseFrontierKeys(*b, &o->bottleneck, &o->locate);
  if (auto m = root.GetTable("mpc")) ParseMpcKeys(*m, &o->mpc);
  if (auto g = root.GetTable("guard")) ParseGuardKeys(*g, &o->guard);
  if (validate) io::WithKeyLocations(config, [&] { o->Validate(); });
  // The guard's site parameters of a planner config: the design's and [analysis] (the env
  // sets its own, envs::EnvConfig::PipelineOptions; `vsl microsim` adds the ramps).
  if (o->guard.enabled && corridor == CorridorKeys::kRequired)
    o->guard.site =
        design::SiteControllability(o->design, ParseDroppedDischarge(config, o->design));
}

ControlOptions ParseControlOptions(const io::Config& config) {
  ControlOptions o;
  ParseControlOptions(config, CorridorKeys::kRequired, &o);
  return o;
}

}  // namespace vsl::control
