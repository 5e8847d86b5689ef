#include "src/control/control_options.h"

#include <cmath>
#include <filesystem>
#include <set>

#include "src/io/config_fields.h"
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

int MaxIterations(const io::ConfigTable& m, const char* key, int def) {
  const int64_t it = m.GetInt(key, def);
  if (it < 1 || it > 100000)
    m.Fail(key, "must be an integer in [1, 100000], got " + FormatValue(static_cast<double>(it)));
  return static_cast<int>(it);
}

int PersistenceUpdates(const io::ConfigTable& b, const char* key, int def) {
  const int64_t k = b.GetInt(key, def);
  if (k < 2 || k > 1000)
    b.Fail(key, "value " + FormatValue(static_cast<double>(k)) + " out of range [2, 1000]");
  return static_cast<int>(k);
}

design::BufferMode ReadBufferMode(const io::ConfigTable& t, const char* key,
                                  design::BufferMode def) {
  const std::string mode = t.GetString(key, design::BufferModeName(def));
  if (mode == "paper") return design::BufferMode::kPaper;
  if (mode == "preventive") return design::BufferMode::kPreventive;
  t.Fail(key, "unknown value \"" + mode + "\" (expected one of \"paper\", \"preventive\")");
}

// av_law: "alpha" | "car_following" (io::ParseAvLaw), held as car_following.
bool ReadCarFollowing(const io::ConfigTable& t, const char* key, bool car_following) {
  return io::ParseAvLaw(t, key,
                        car_following ? model::AvLaw::kCarFollowing : model::AvLaw::kAlpha) ==
         model::AvLaw::kCarFollowing;
}

IdentifyOn ReadIdentifyOn(const io::ConfigTable& b, const char* key, IdentifyOn def) {
  const std::string on = b.GetString(key, IdentifyOnName(def));
  if (on == "segments") return IdentifyOn::kSegments;
  if (on == "fused") return IdentifyOn::kFused;
  b.Fail(key, "unknown value \"" + on + "\" (expected \"segments\" or \"fused\")");
}

design::KernelType ReadKernel(const io::ConfigTable& s, const char* key, design::KernelType def) {
  if (!s.Has(key)) return def;
  try {
    return design::ParseKernel(s.GetString(key), s.Path(key));
  } catch (const InputError& e) {
    throw InputError(s.Where(key) + ": " + e.what());
  }
}

// The keys of each table, bound to their fields (src/io/config_fields.h); the bounds are
// the options' Validate(). [planner]'s corridor keys (allowed or not, lanes against
// lane_nums) are ParsePlannerTable's, [fd]'s calibration ParseControlOptions'.
struct PlannerKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("fusion_cell_m", o.fusion_cell_m);
    f("fusion_window_s", o.fusion_window_s);
    f("max_snapshot_age_s", o.max_snapshot_age_s);
    f("max_speed_mps", o.max_speed_mps);
    f("max_gap_m", o.max_gap_m);
    f("density_channel", o.density_channel);
    f("vehicle_length_m", o.vehicle_length_m);
    f("lanes_per_profile", o.lanes_per_profile);
    f("count_penetration", o.count_penetration);
    f("zone_inputs", o.zone_inputs.enabled);
  }
};

struct BufferKeys {
  template <class Self, class F>
  static void Fields(Self& d, F& f) {
    f.Parsed("mode", d.mode, ReadBufferMode);
    f("queue_density_veh_per_m", d.queue_density_veh_per_m);
    f("decel_mps2", d.decel_mps2);
    f("max_buffer_length_m", d.max_buffer_length_m);
    f("min_target_speed_mps", d.min_target_speed_mps);
    f("solver_tolerance_m", d.solver_tolerance_m);
    f("metered_capacity_veh_per_s", d.metered_capacity_veh_per_s);
    f("alpha", d.law.alpha);
    f.Parsed("av_law", d.law.car_following, ReadCarFollowing);
    f("release_before_m", d.release_before_m);
    f("switch_on_s", d.switch_on_s);
    f("jam_spacing_m", d.law.jam_spacing_m);
    f("time_headway_s", d.law.time_headway_s);
    f("release_margin", d.release_margin);
    f("min_excess_veh", d.min_excess_veh);
    f("hold_time_s", d.hold_time_s);
    f("lookahead_m", d.lookahead_m);
    f.Parsed("gap_in_buffer", d.gap_in_buffer, Gap);
    f.Parsed("gap_in_deceleration", d.gap_in_deceleration, Gap);
    f.Parsed("gap_elsewhere", d.gap_elsewhere, Gap);
  }
};

struct MpcKeys {
  template <class Self, class F>
  static void Fields(Self& c, F& f) {
    f("d_max_m", c.d_max_m);
    f("v_min_mps", c.v_min_mps);
    f("v_max_mps", c.v_max_mps);
    f("horizon_m", c.horizon_m);
    f("time_step_s", c.time_step_s);
    f("eta_min_speed_mps", c.eta_min_speed_mps);
    f.Parsed("max_iterations", c.max_iterations, MaxIterations);
    f("tolerance", c.tolerance);
  }
};

// [bottleneck] fills two structs: the frontier tracker's and the locator's.
struct Bottleneck {
  design::FrontierOptions* frontier;
  LocateOptions* locate;
};
struct BottleneckKeys {
  template <class F>
  static void Fields(const Bottleneck& b, F& f) {
    design::FrontierOptions& r = *b.frontier;
    LocateOptions& l = *b.locate;
    f("congested_speed_mps", r.congested_speed_mps);
    f("min_speed_drop_mps", r.min_speed_drop_mps);
    f.Parsed("persistence_updates", r.persistence_updates, PersistenceUpdates);
    f("standing_tolerance_m", r.standing_tolerance_m);
    f("max_match_distance_m", r.max_match_distance_m);
    f("min_shock_speed_mps", r.min_shock_speed_mps);
    f("shock_residual_tolerance_m", r.shock_residual_tolerance_m);
    f("known_m", l.known_m);
    f("identify", l.identify);
    f("known_match_m", l.known_match_m);
    f("frontier_spacing_m", l.frontier_spacing_m);
    f.Parsed("identify_on", l.identify_on, ReadIdentifyOn);
  }
};

struct SmoothingKeys {
  template <class Self, class F>
  static void Fields(Self& k, F& f) {
    f.Parsed("kernel", k.kernel, ReadKernel);
    f("window_m", k.window_m);
    f("sigma_m", k.sigma_m);
  }
};

struct GuardKeys {
  template <class Self, class F>
  static void Fields(Self& g, F& f) {
    f("enabled", g.enabled);
  }
};

// [fd] without calibration_csv: the FD itself.
struct FdKeys {
  template <class Self, class F>
  static void Fields(Self& fd, F& f) {
    f("gamma_mps", fd.gamma_mps);
    f("rho_max_veh_per_m", fd.rho_max_veh_per_m);
  }
};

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
  io::ReadFields(p, *o, PlannerKeys{});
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
  zone_inputs.Validate("zone_inputs");
  if (zone_inputs.enabled && (zone_inputs.zone.start_m < start_m || zone_inputs.zone.end_m > end_m))
    FailOption("zone_inputs", "start_m", zone_inputs.zone.start_m,
               "a zone inside the corridor [planner.start_m, planner.end_m] = [" +
                   FormatValue(start_m) + ", " + FormatValue(end_m) + "] (end_m " +
                   FormatValue(zone_inputs.zone.end_m) + ")");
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
  io::ReadFields(t, *d, BufferKeys{});
}

void ParseMpcKeys(const io::ConfigTable& m, MpcOptions* o) { io::ReadFields(m, *o, MpcKeys{}); }

void ParseFrontierKeys(const io::ConfigTable& b, design::FrontierOptions* f,
                       LocateOptions* locate) {
  const Bottleneck both{f, locate};
  io::ReadFields(b, both, BottleneckKeys{});
}

void ParseKernelKeys(const io::ConfigTable& s, design::KernelOptions* k) {
  io::ReadFields(s, *k, SmoothingKeys{});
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
  io::ReadFields(g, *o, GuardKeys{});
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
      io::ReadFields(*f, o->design.fd, FdKeys{});
    }
  }
  if (auto b = root.GetTable("buffer")) ParseDesignKeys(*b, &o->design);
  if (auto b = root.GetTable("bottleneck")) ParseFrontierKeys(*b, &o->bottleneck, &o->locate);
  if (auto m = root.GetTable("mpc")) ParseMpcKeys(*m, &o->mpc);
  if (auto g = root.GetTable("guard")) ParseGuardKeys(*g, &o->guard);
  if (auto z = root.GetTable("zone_inputs")) {
    if (corridor == CorridorKeys::kForbidden)
      root.Fail("zone_inputs",
                "not allowed in an environment config: planner.zone_inputs estimates the "
                "road's own [[road.zone]]");
    if (!o->zone_inputs.enabled)
      root.Fail("zone_inputs", "only read with planner.zone_inputs = true");
    o->zone_inputs.zone = io::ParseZone(*z, o->end_m, o->design.fd.rho_max_veh_per_m);
  } else if (o->zone_inputs.enabled && corridor == CorridorKeys::kRequired) {
    root.Fail("zone_inputs",
              "missing required table [zone_inputs] (planner.zone_inputs = true estimates "
              "that zone's capacity)");
  }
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
