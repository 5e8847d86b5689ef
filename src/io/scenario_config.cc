#include "src/io/scenario_config.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

#include "src/util/input_error.h"

namespace vsl::io {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Guards against configs that would allocate absurd amounts of memory by mistake.
constexpr int64_t kMaxCells = 10'000'000;
constexpr double kMaxFrames = 1e7;

// Positive, finite number.
double GetPositive(const ConfigTable& t, const std::string& key) {
  return t.CheckRangeOpen(key, t.GetDouble(key), 0.0, kInf);
}

// An interval [start_m, end_m) inside the road [0, length_m].
void GetInterval(const ConfigTable& t, double length_m, double& start, double& end) {
  start = t.CheckRange("start_m", t.GetDouble("start_m"), 0.0, length_m);
  end = t.CheckRange("end_m", t.GetDouble("end_m"), 0.0, length_m);
  if (!(start < end))
    t.Fail("end_m",
           "value " + FormatValue(end) + " must be greater than start_m = " + FormatValue(start));
}

// The tabulated zone law (road.h DynamicZoneLaw): two arrays of equal length >= 2, the
// densities strictly increasing in [0, rho_max], the speeds in (0, the zone's limit] (the
// solver's CFL bound takes the zone's limit as its top speed).
void ParseZoneTable(const ConfigTable& zone, double rho_max, double speed_limit_mps,
                    model::DynamicZoneLaw* law) {
  for (const char* k : {"table_density_veh_per_m", "table_speed_mps"})
    if (!zone.Has(k))
      zone.Fail(k,
                "missing: a tabulated zone law needs both table_density_veh_per_m and "
                "table_speed_mps");
  const std::vector<double> k = zone.GetDoubleArray("table_density_veh_per_m");
  const std::vector<double> v = zone.GetDoubleArray("table_speed_mps");
  if (k.size() < 2)
    zone.Fail("table_density_veh_per_m",
              "has " + std::to_string(k.size()) + " point(s): a table needs at least 2");
  if (v.size() != k.size())
    zone.Fail("table_speed_mps", "has " + std::to_string(v.size()) +
                                     " points, table_density_veh_per_m has " +
                                     std::to_string(k.size()) + ": they must pair up");
  for (size_t i = 0; i < k.size(); ++i) {
    if (!(std::isfinite(k[i]) && k[i] >= 0.0 && k[i] <= rho_max))
      zone.Fail("table_density_veh_per_m",
                "element " + std::to_string(i) + " = " + FormatValue(k[i]) +
                    " outside [0, road.rho_max_veh_per_m = " + FormatValue(rho_max) + "]");
    if (i > 0 && !(k[i] > k[i - 1]))
      zone.Fail("table_density_veh_per_m",
                "element " + std::to_string(i) + " = " + FormatValue(k[i]) +
                    " must be greater than element " + std::to_string(i - 1) + " = " +
                    FormatValue(k[i - 1]) + " (densities strictly increasing)");
    if (!(std::isfinite(v[i]) && v[i] > 0.0 && v[i] <= speed_limit_mps))
      zone.Fail("table_speed_mps", "element " + std::to_string(i) + " = " + FormatValue(v[i]) +
                                       " out of range (0, " + FormatValue(speed_limit_mps) +
                                       "]: must be > 0 and at most the zone's speed_limit_mps");
  }
  law->table_density_veh_per_m = k;
  law->table_speed_mps = v;
}

}  // namespace

ConfigTable RequireTable(const ConfigTable& parent, const std::string& key) {
  std::optional<ConfigTable> t = parent.GetTable(key);
  if (!t) parent.Fail(key, "missing required table [" + parent.Path(key) + "]");
  return *t;
}

model::ZoneSpec ParseZone(const ConfigTable& zone, double length_m, double rho_max) {
  model::ZoneSpec z;
  GetInterval(zone, length_m, z.start_m, z.end_m);
  z.speed_limit_mps = GetPositive(zone, "speed_limit_mps");
  z.dynamic = zone.GetBool("dynamic", false);
  static const char* kLawKeys[] = {"onset_density_veh_per_m", "full_density_veh_per_m",
                                   "congested_speed_limit_mps"};
  static const char* kTableKeys[] = {"table_density_veh_per_m", "table_speed_mps"};
  if (!z.dynamic) {
    for (const char* k : kLawKeys)
      if (zone.Has(k)) zone.Fail(k, "only allowed in a dynamic zone (dynamic = true)");
    for (const char* k : kTableKeys)
      if (zone.Has(k)) zone.Fail(k, "only allowed in a dynamic zone (dynamic = true)");
    return z;
  }
  if (zone.Has("table_density_veh_per_m") || zone.Has("table_speed_mps")) {
    ParseZoneTable(zone, rho_max, z.speed_limit_mps, &z.law);
    for (const char* k : kLawKeys)
      if (zone.Has(k))
        zone.Fail(k,
                  "not allowed beside table_density_veh_per_m / table_speed_mps (a "
                  "tabulated law has no onset, full density or congested limit)");
    return z;
  }
  // Dynamic zone law (road.h DynamicZoneLaw): gamma_z = speed_limit up to onset, linear down
  // to congested_speed_limit at full density.
  auto& law = z.law;
  law.onset_density_veh_per_m = zone.CheckRange(
      "onset_density_veh_per_m", zone.GetDouble("onset_density_veh_per_m"), 0.0, rho_max);
  law.full_density_veh_per_m = zone.CheckRange(
      "full_density_veh_per_m", zone.GetDouble("full_density_veh_per_m"), 0.0, rho_max);
  if (!(law.full_density_veh_per_m > law.onset_density_veh_per_m))
    zone.Fail("full_density_veh_per_m", "value " + FormatValue(law.full_density_veh_per_m) +
                                            " must be greater than onset_density_veh_per_m = " +
                                            FormatValue(law.onset_density_veh_per_m));
  const double c = zone.GetDouble("congested_speed_limit_mps");
  if (!(c > 0.0 && c <= z.speed_limit_mps))
    zone.Fail("congested_speed_limit_mps",
              "value " + FormatValue(c) + " out of range (0, " + FormatValue(z.speed_limit_mps) +
                  "]: must be > 0 and at most the zone's speed_limit_mps");
  law.congested_speed_limit_mps = c;
  return z;
}

model::RoadSpec ParseRoad(const ConfigTable& road) {
  model::RoadSpec s;
  s.length_m = GetPositive(road, "length_m");
  const int64_t cells = road.GetInt("cells");
  if (cells < 2 || cells > kMaxCells)
    road.Fail("cells", "value " + std::to_string(cells) + " out of range [2, " +
                           std::to_string(kMaxCells) + "]");
  s.cells = static_cast<int>(cells);
  s.rho_max_veh_per_m = GetPositive(road, "rho_max_veh_per_m");
  s.speed_limit_mps = GetPositive(road, "speed_limit_mps");
  s.probes_m = road.GetDoubleArray("probes_m", {});
  for (size_t i = 0; i < s.probes_m.size(); ++i) {
    const double p = s.probes_m[i];
    if (!(p >= 0.0 && p <= s.length_m))
      road.Fail("probes_m", "element " + std::to_string(i) + " = " + FormatValue(p) +
                                " outside the road [0, " + FormatValue(s.length_m) + "]");
  }
  for (const ConfigTable& z : road.GetTableArray("zone"))
    s.zones.push_back(ParseZone(z, s.length_m, s.rho_max_veh_per_m));
  return s;
}

model::UpstreamBoundary ParseUpstream(const ConfigTable& t, const std::string& key) {
  const std::string v = t.GetString(key, "free");
  if (v == "free") return model::UpstreamBoundary::kFree;
  if (v == "inflow") return model::UpstreamBoundary::kInflow;
  t.Fail(key, "unknown value \"" + v + "\" (expected \"free\" or \"inflow\")");
}

model::DownstreamBoundary ParseDownstream(const ConfigTable& t, const std::string& key) {
  const std::string v = t.GetString(key, "free");
  if (v == "free") return model::DownstreamBoundary::kFree;
  if (v == "open") return model::DownstreamBoundary::kOpen;
  t.Fail(key, "unknown value \"" + v + "\" (expected \"free\" or \"open\")");
}

model::AvLaw ParseAvLaw(const ConfigTable& t, const std::string& key, model::AvLaw def) {
  const std::string v = t.GetString(key, def == model::AvLaw::kAlpha ? "alpha" : "car_following");
  if (v == "alpha") return model::AvLaw::kAlpha;
  if (v == "car_following") return model::AvLaw::kCarFollowing;
  t.Fail(key, "unknown value \"" + v + "\" (expected one of \"alpha\", \"car_following\")");
}

void ParseBoundary(const ConfigTable* boundary, model::RoadSpec& spec) {
  spec.upstream = model::UpstreamBoundary::kFree;
  spec.downstream = model::DownstreamBoundary::kFree;
  spec.inflow_veh_per_s = 0.0;
  if (boundary == nullptr) return;
  const ConfigTable& b = *boundary;
  spec.upstream = ParseUpstream(b, "upstream");
  spec.downstream = ParseDownstream(b, "downstream");
  if (spec.upstream == model::UpstreamBoundary::kInflow) {
    spec.inflow_veh_per_s =
        b.CheckRange("inflow_veh_per_s", b.GetDouble("inflow_veh_per_s"), 0.0, kInf);
  } else if (b.Has("inflow_veh_per_s")) {
    // DESIGN.md section 5 shows inflow_veh_per_s next to upstream = "free"; it is accepted
    // (and checked) so such configs stay valid, but only an inflow boundary uses it.
    b.CheckRange("inflow_veh_per_s", b.GetDouble("inflow_veh_per_s"), 0.0, kInf);
  }
}

std::vector<double> ParseInitialDensity(const ConfigTable& initial, const model::RoadSpec& spec) {
  const double rho_max = spec.rho_max_veh_per_m;
  const double uniform =
      initial.CheckRange("density_veh_per_m", initial.GetDouble("density_veh_per_m"), 0.0, rho_max);
  std::vector<double> rho(spec.cells, uniform);
  const double dx = spec.length_m / spec.cells;
  for (const ConfigTable& p : initial.GetTableArray("piece")) {
    double start, end;
    GetInterval(p, spec.length_m, start, end);
    const double d =
        p.CheckRange("density_veh_per_m", p.GetDouble("density_veh_per_m"), 0.0, rho_max);
    for (int j = 0; j < spec.cells; ++j) {
      const double xc = (j + 0.5) * dx;
      if (xc >= start && xc < end) rho[j] = d;
    }
  }
  return rho;
}

std::vector<model::AvState> ParseAvs(const ConfigTable& root, const model::RoadSpec& spec) {
  std::vector<model::AvState> avs;
  const std::vector<ConfigTable> tables = root.GetTableArray("av");
  for (size_t i = 0; i < tables.size(); ++i) {
    const ConfigTable& a = tables[i];
    model::AvState av;
    const double y = a.GetDouble("position_m");
    if (!(y >= 0.0 && y < spec.length_m))
      a.Fail("position_m", "value " + FormatValue(y) + " outside the road [0, " +
                               FormatValue(spec.length_m) + ")");
    av.position_m = y;
    av.max_speed_mps = GetPositive(a, "max_speed_mps");
    av.law = ParseAvLaw(a, "law", model::AvLaw::kAlpha);
    if (av.law == model::AvLaw::kAlpha) {
      av.alpha = a.CheckRangeOpen("alpha", a.GetDouble("alpha"), 0.0, 1.0);
    } else {
      // One lane (src/model/road.h AvLaw): the AV's platoon flows at w / (s + w T).
      av.jam_spacing_m = GetPositive(a, "jam_spacing_m");
      av.time_headway_s = GetPositive(a, "time_headway_s");
    }
    av.on_road = true;
    av.speed_mps = 0.0;
    av.id = static_cast<int64_t>(i);
    avs.push_back(av);
  }
  return avs;
}

SimOptions ParseSim(const ConfigTable& sim, model::RoadSpec& spec) {
  SimOptions o;
  o.t_final_s = GetPositive(sim, "t_final_s");
  // cfl = 1 is the Godunov limit; (0, 1] as in DESIGN.md section 5.
  const double cfl = sim.GetDouble("cfl", 0.9);
  if (!(cfl > 0.0 && cfl <= 1.0))
    sim.Fail("cfl", "value " + FormatValue(cfl) + " out of range (0, 1]");
  spec.cfl = cfl;
  o.output_every_s = sim.GetDouble("output_every_s", 1.0);
  if (!(o.output_every_s > 0.0))
    sim.Fail("output_every_s", "value " + FormatValue(o.output_every_s) + " must be > 0");
  if (o.t_final_s / o.output_every_s > kMaxFrames)
    sim.Fail("output_every_s", "value " + FormatValue(o.output_every_s) + " gives more than " +
                                   FormatValue(kMaxFrames) +
                                   " frames for t_final_s = " + FormatValue(o.t_final_s));
  const int64_t threads = sim.GetInt("threads", 0);
  if (threads < 0 || threads > 4096)
    sim.Fail("threads", "value " + std::to_string(threads) + " out of range [0, 4096]");
  o.threads = static_cast<int>(threads);
  return o;
}

Scenario ParseScenario(const ConfigTable& root) {
  Scenario sc;
  sc.road = ParseRoad(RequireTable(root, "road"));
  std::optional<ConfigTable> boundary = root.GetTable("boundary");
  ParseBoundary(boundary ? &*boundary : nullptr, sc.road);
  sc.initial_density = ParseInitialDensity(RequireTable(root, "initial"), sc.road);
  sc.avs = ParseAvs(root, sc.road);
  sc.sim = ParseSim(RequireTable(root, "sim"), sc.road);
  // Model-side contract check (a backstop: everything above already named file and line).
  WithKeyLocations(root.config(), [&] { sc.road.Validate(); });
  return sc;
}

std::vector<double> OutputTimes(const SimOptions& sim) {
  std::vector<double> t;
  // k * dt rather than repeated addition, so frames do not drift.
  for (int64_t k = 0;; ++k) {
    const double tk = static_cast<double>(k) * sim.output_every_s;
    if (tk >= sim.t_final_s - 1e-9 * sim.output_every_s) break;
    t.push_back(tk);
  }
  t.push_back(sim.t_final_s);
  return t;
}

}  // namespace vsl::io
