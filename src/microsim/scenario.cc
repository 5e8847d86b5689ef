#include "src/microsim/scenario.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "src/io/config_fields.h"
#include "src/util/input_error.h"

extern char** environ;

namespace vsl::microsim {
namespace {

[[noreturn]] void Fail(const std::string& prefix, const char* key, double v,
                       const std::string& rule) {
  throw InputError(prefix + "." + key + " = " + FormatValue(v) + ": " + rule);
}

void Positive(const std::string& prefix, const char* key, double v) {
  if (!(std::isfinite(v) && v > 0.0)) Fail(prefix, key, v, "must be finite and > 0");
}

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f << text;
  f.close();
  if (!f) throw std::runtime_error("cannot write " + path);
}

std::string Slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// One vType. `noise` selects the car-following model (scenario.h, human variability).
std::string VTypeXml(const char* id, const IdmDriver& d, double tau, double probability,
                     const char* color, const HumanNoiseOptions& noise) {
  std::ostringstream os;
  const char* model = noise.model == HumanNoiseModel::kEidm     ? "EIDM"
                      : noise.model == HumanNoiseModel::kKrauss ? "Krauss"
                                                                : "IDM";
  os << "  <vType id=\"" << id << "\" vClass=\"passenger\" carFollowModel=\"" << model
     << "\" accel=\"" << Num(d.accel_mps2) << "\" decel=\"" << Num(d.decel_mps2)
     << "\" emergencyDecel=\"9\" tau=\"" << Num(tau) << "\" minGap=\"" << Num(d.min_gap_m)
     << "\" length=\"" << Num(d.length_m) << "\"";
  if (noise.model != HumanNoiseModel::kKrauss) os << " delta=\"" << Num(d.delta) << "\"";
  if (noise.model == HumanNoiseModel::kEidm)
    os << " treaction=\"" << Num(noise.reaction_time_s) << "\" sigmagap=\"" << Num(noise.sigma_gap)
       << "\" sigmaleader=\"" << Num(noise.sigma_leader) << "\" sigmaerror=\""
       << Num(noise.sigma_error) << "\" tPersEstimate=\"" << Num(noise.estimate_persistence_s)
       << "\" tPersDrive=\"" << Num(noise.drive_persistence_s) << "\" ccoolness=\""
       << Num(noise.coolness) << "\"";
  if (noise.model == HumanNoiseModel::kKrauss) os << " sigma=\"" << Num(noise.sigma) << "\"";
  if (noise.action_step_s > 0.0) os << " actionStepLength=\"" << Num(noise.action_step_s) << "\"";
  os << " speedFactor=\"" << Num(d.speed_factor) << "\" speedDev=\"" << Num(d.speed_dev)
     << "\" emissionClass=\"" << d.emission_class << "\" probability=\"" << Num(probability)
     << "\" color=\"" << color << "\"/>\n";
  return os.str();
}

// Piecewise-linear q(t) with knots (times, flows), constant outside.
double Interpolate(const std::vector<double>& times, const std::vector<double>& flows, double t) {
  if (flows.size() == 1 || t <= times.front()) return flows.front();
  if (t >= times.back()) return flows.back();
  const std::size_t j =
      static_cast<std::size_t>(std::upper_bound(times.begin(), times.end(), t) - times.begin());
  const double s = (t - times[j - 1]) / (times[j] - times[j - 1]);
  return flows[j - 1] + s * (flows[j] - flows[j - 1]);
}

// One <flow> element.
void FlowXml(std::ostringstream& os, const std::string& id, const char* route, double a, double b,
             double q, bool poisson, const char* depart_lane) {
  os << "  <flow id=\"" << id << "\" type=\"mix\" route=\"" << route << "\" begin=\"" << Num(a)
     << "\" end=\"" << Num(b) << "\" ";
  if (poisson)
    os << "period=\"exp(" << Num(q / 3600.0) << ")\"";
  else
    os << "vehsPerHour=\"" << Num(q) << "\"";
  os << " departLane=\"" << depart_lane << "\" departPos=\"base\" departSpeed=\"desired\"/>\n";
}

// Validate() messages start with "<table>.<key>" (Fail above, ZoneLaw::Validate, ...): the
// config's file and line of that key go in front, in io::ConfigTable::Fail's format.
std::string LocateKeyError(const io::Config& config, const std::string& what) {
  const std::size_t end = what.find_first_of(" :");
  const std::string dotted = what.substr(0, end);
  const std::size_t dot = dotted.find('.');
  if (end == std::string::npos || dot == std::string::npos)
    return config.source_name() + ": " + what;
  const std::string table = dotted.substr(0, dot), key = dotted.substr(dot + 1);
  const auto t = config.root().GetTable(table);
  if (!t) return config.source_name() + ": key '" + dotted + "' (default): " + what;
  return t->Where(key) + ": key '" + dotted + "': " + what;
}

}  // namespace

void IdmDriver::Validate(const std::string& prefix) const {
  Positive(prefix, "accel_mps2", accel_mps2);
  Positive(prefix, "decel_mps2", decel_mps2);
  Positive(prefix, "tau_s", tau_s);
  if (!(std::isfinite(min_gap_m) && min_gap_m >= 0.0))
    Fail(prefix, "min_gap_m", min_gap_m, "must be >= 0");
  Positive(prefix, "length_m", length_m);
  Positive(prefix, "delta", delta);
  Positive(prefix, "speed_factor", speed_factor);
  if (!(std::isfinite(speed_dev) && speed_dev >= 0.0 && speed_dev < 1.0))
    Fail(prefix, "speed_dev", speed_dev, "must be in [0, 1)");
  if (emission_class.empty() || emission_class.find_first_of("\"<>&") != std::string::npos)
    throw InputError(prefix +
                     ".emission_class: must be a SUMO emission class such as "
                     "\"HBEFA3/PC_G_EU4\", got \"" +
                     emission_class + "\"");
}

void DemandOptions::Validate(const std::string& prefix) const {
  if (times_s.empty() || times_s.size() != flow_veh_per_h.size())
    throw InputError(prefix + ".times_s and " + prefix +
                     ".flow_veh_per_h: need the same, non-zero number of knots (got " +
                     std::to_string(times_s.size()) + " and " +
                     std::to_string(flow_veh_per_h.size()) + ")");
  for (std::size_t i = 0; i < times_s.size(); ++i) {
    if (!std::isfinite(times_s[i]) || (i > 0 && !(times_s[i] > times_s[i - 1])))
      Fail(prefix, "times_s", times_s[i], "knots must be finite and strictly increasing");
    if (!(std::isfinite(flow_veh_per_h[i]) && flow_veh_per_h[i] >= 0.0 &&
          flow_veh_per_h[i] <= 20000.0))
      Fail(prefix, "flow_veh_per_h", flow_veh_per_h[i], "must be in [0, 20000]");
  }
  Positive(prefix, "piece_s", piece_s);
  if (!(std::isfinite(av_share) && av_share >= 0.0 && av_share <= 1.0))
    Fail(prefix, "av_share", av_share, "must be in [0, 1]");
  if (platoon) {
    if (platoon_vehicles < 1 || platoon_vehicles > 1000000)
      Fail(prefix, "platoon_vehicles", platoon_vehicles, "must be an integer in [1, 1000000]");
    if (!(std::isfinite(platoon_speed_mps) && platoon_speed_mps > 0.0 && platoon_speed_mps <= 60.0))
      Fail(prefix, "platoon_speed_mps", platoon_speed_mps, "must be in (0, 60]");
    if (!(std::isfinite(platoon_time_gap_s) && platoon_time_gap_s > 0.0 &&
          platoon_time_gap_s <= 60.0))
      Fail(prefix, "platoon_time_gap_s", platoon_time_gap_s, "must be in (0, 60]");
  }
}

double DemandOptions::PlatoonRate(double t, double vehicle_length_m) const {
  const double headway_s =
      (platoon_time_gap_s * platoon_speed_mps + vehicle_length_m) / platoon_speed_mps;
  return t >= 0.0 && t < platoon_vehicles * headway_s ? 1.0 / headway_s : 0.0;
}

double DemandOptions::FlowAt(double t) const { return Interpolate(times_s, flow_veh_per_h, t); }

double DemandOptions::MeanFlow(double a, double b) const {
  if (!(b > a)) return FlowAt(a);
  // Trapezoids between a, the knots inside (a, b), and b: exact for a piecewise-linear q.
  double area = 0.0, t = a, q = FlowAt(a);
  for (double k : times_s) {
    if (k <= a || k >= b) continue;
    const double qk = FlowAt(k);
    area += 0.5 * (q + qk) * (k - t);
    t = k;
    q = qk;
  }
  area += 0.5 * (q + FlowAt(b)) * (b - t);
  return area / (b - a);
}

void ObservationOptions::Validate(const std::string& prefix) const {
  Positive(prefix, "interval_s", interval_s);
  if (!(std::isfinite(latency_s) && latency_s >= 0.0))
    Fail(prefix, "latency_s", latency_s, "must be >= 0");
  const double r = latency_s / interval_s;
  if (std::fabs(r - std::round(r)) > 1e-9)
    Fail(prefix, "latency_s", latency_s,
         "must be a multiple of interval_s = " + FormatValue(interval_s) +
             " (snapshots are whole intervals)");
  Positive(prefix, "segment_length_m", segment_length_m);
  Positive(prefix, "ping_period_s", ping_period_s);
}

void AvControlOptions::Validate(const std::string& prefix) const {
  for (double t : tau_by_gap_s) Positive(prefix, "tau_by_gap_s", t);
  if (!(std::isfinite(min_target_speed_mps) && min_target_speed_mps >= 0.0))
    Fail(prefix, "min_target_speed_mps", min_target_speed_mps, "must be >= 0");
  for (double v : probe_speeds_mps)
    if (!(std::isfinite(v) && v >= 0.0 && v <= 100.0))
      Fail(prefix, "probe_speeds_mps", v, "must be in [0, 100]");
}

void HumanNoiseOptions::Validate(const std::string& prefix) const {
  if (!(std::isfinite(reaction_time_s) && reaction_time_s >= 0.0 && reaction_time_s <= 5.0))
    Fail(prefix, "reaction_time_s", reaction_time_s, "must be in [0, 5]");
  auto unit = [&](const char* key, double v) {
    if (!(std::isfinite(v) && v >= 0.0 && v <= 1.0)) Fail(prefix, key, v, "must be in [0, 1]");
  };
  unit("sigma_gap", sigma_gap);
  unit("sigma_leader", sigma_leader);
  unit("sigma_error", sigma_error);
  unit("sigma", sigma);
  unit("coolness", coolness);
  if (!(std::isfinite(action_step_s) && action_step_s >= 0.0 && action_step_s <= 5.0))
    Fail(prefix, "action_step_s", action_step_s, "must be in [0, 5] (0: every step)");
  Positive(prefix, "estimate_persistence_s", estimate_persistence_s);
  Positive(prefix, "drive_persistence_s", drive_persistence_s);
}

void RampOptions::Validate(const std::string& prefix) const {
  Positive(prefix, "on_length_m", on_length_m);
  Positive(prefix, "off_length_m", off_length_m);
  if (on_flow_veh_per_h.empty())
    throw InputError(prefix + ".on_flow_veh_per_h: needs at least one value");
  for (double q : on_flow_veh_per_h)
    if (!(std::isfinite(q) && q >= 0.0 && q <= 5000.0))
      Fail(prefix, "on_flow_veh_per_h", q, "must be in [0, 5000] (one lane)");
  if (!(std::isfinite(off_share) && off_share >= 0.0 && off_share < 1.0))
    Fail(prefix, "off_share", off_share, "must be in [0, 1)");
}

double RampOptions::OnFlowAt(const std::vector<double>& times_s, double t) const {
  return Interpolate(times_s, on_flow_veh_per_h, t);
}

void OutputOptions::Validate(const std::string& prefix) const {
  Positive(prefix, "edie_dx_m", edie_dx_m);
  Positive(prefix, "edie_dt_s", edie_dt_s);
  Positive(prefix, "map_dx_m", map_dx_m);
  Positive(prefix, "map_dt_s", map_dt_s);
  Positive(prefix, "av_sample_s", av_sample_s);
  const double a = congested_window_s[0], b = congested_window_s[1];
  if (!(std::isfinite(a) && std::isfinite(b) && a >= 0.0 && b > a))
    Fail(prefix, "congested_window_s", b, "needs [start, end] with 0 <= start < end");
  Positive(prefix, "av_frame_dx_m", av_frame_dx_m);
  Positive(prefix, "av_frame_range_m", av_frame_range_m);
  const double r = av_frame_range_m / av_frame_dx_m;
  if (std::fabs(r - std::round(r)) > 1e-9)
    Fail(prefix, "av_frame_range_m", av_frame_range_m,
         "must be a multiple of av_frame_dx_m = " + FormatValue(av_frame_dx_m));
}

void MicrosimOptions::Validate() const {
  Positive("corridor", "length_m", length_m);
  Positive("corridor", "speed_limit_mps", speed_limit_mps);
  if (lanes < 1 || lanes > 8) Fail("corridor", "lanes", lanes, "must be an integer in [1, 8]");
  if (!(step_length_s >= 0.01 && step_length_s <= 2.0))
    Fail("sim", "step_length_s", step_length_s, "must be in [0.01, 2]");
  Positive("sim", "duration_s", duration_s);
  if (netconvert.empty()) throw InputError("sim.netconvert: must name the netconvert program");
  zone.Validate("zone");
  if (!(zone.end_m < length_m))
    Fail("zone", "end_m", zone.end_m,
         "must lie inside the corridor (< corridor.length_m = " + FormatValue(length_m) + ")");
  demand.Validate("demand");
  human.Validate("human");
  human_noise.Validate("human_noise");
  if (human_noise.action_step_s > 0.0) {
    const double r = human_noise.action_step_s / step_length_s;
    if (r < 1.0 - 1e-9 || std::fabs(r - std::round(r)) > 1e-9)
      Fail("human_noise", "action_step_s", human_noise.action_step_s,
           "must be a multiple of sim.step_length_s = " + FormatValue(step_length_s));
  }
  av.Validate("av");
  av_controller.Validate("av_controller");
  if (ramps.enabled && demand.platoon)
    throw InputError(
        "demand.mode: \"platoon\" needs ramps.enabled = false (the platoon is the corridor's only "
        "demand)");
  if (ramps.enabled) {
    ramps.Validate("ramps");
    if (ramps.on_flow_veh_per_h.size() != 1 &&
        ramps.on_flow_veh_per_h.size() != demand.times_s.size())
      throw InputError("ramps.on_flow_veh_per_h: needs one value or one per demand.times_s knot (" +
                       std::to_string(demand.times_s.size()) + "), got " +
                       std::to_string(ramps.on_flow_veh_per_h.size()));
    if (!(ramps.on_length_m < zone.start_m))
      Fail("ramps", "on_length_m", ramps.on_length_m,
           "must be shorter than zone.start_m = " + FormatValue(zone.start_m) +
               " (the ramp runs beside the corridor)");
  }
  observation.Validate("observation");
  const double k = observation.interval_s / step_length_s;
  if (std::fabs(k - std::round(k)) > 1e-9)
    Fail("observation", "interval_s", observation.interval_s,
         "must be a multiple of sim.step_length_s = " + FormatValue(step_length_s));
  output.Validate("output");
}

IdmEquilibrium HumanEquilibrium(const MicrosimOptions& o) {
  IdmEquilibrium e;
  e.desired_speed_mps = o.human.speed_factor * o.speed_limit_mps;
  e.time_headway_s = o.human.tau_s;
  e.min_gap_m = o.human.min_gap_m;
  e.length_m = o.human.length_m;
  e.delta = o.human.delta;
  return e;
}

namespace {

// The keys of each table ParseMicrosimOptions reads, bound to their fields
// (src/io/config_fields.h); the bounds and cross-key rules are the structs' Validate().
struct CorridorKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("length_m", o.length_m);
    f("speed_limit_mps", o.speed_limit_mps);
    f.IntInRange("lanes", o.lanes, 1, 8);
  }
};

struct SimKeys {
  template <class Self, class F>
  static void Fields(Self& o, F& f) {
    f("step_length_s", o.step_length_s);
    f("ballistic", o.ballistic);
    f("duration_s", o.duration_s);
    f("netconvert", o.netconvert);
  }
};

struct ZoneKeys {
  template <class Self, class F>
  static void Fields(Self& z, F& f) {
    f("start_m", z.start_m);
    f("end_m", z.end_m);
    f("onset_density_veh_per_m", z.onset_density_veh_per_m);
    f("full_density_veh_per_m", z.full_density_veh_per_m);
    f("congested_speed_limit_mps", z.congested_speed_limit_mps);
    f.Choice("law", z.kind, {ZoneLawKind::kPiecewiseLinear, ZoneLawKind::kIdmEquilibrium},
             ZoneLawKindName);
    f("coefficient", z.coefficient);
    f("forced_decel_mps2", z.forced_decel_mps2);
    f("avs_controlled", z.avs_controlled);
  }
};

const char* ArrivalsName(bool poisson) { return poisson ? "poisson" : "uniform"; }
const char* DemandModeName(bool platoon) { return platoon ? "platoon" : "flow"; }

struct DemandKeys {
  template <class Self, class F>
  static void Fields(Self& d, F& f) {
    f("times_s", d.times_s);
    f("flow_veh_per_h", d.flow_veh_per_h);
    f("piece_s", d.piece_s);
    f("av_share", d.av_share);
    f.Choice("arrivals", d.poisson, {true, false}, ArrivalsName);
    f.Choice("mode", d.platoon, {false, true}, DemandModeName);
    f.IntInRange("platoon_vehicles", d.platoon_vehicles, 1, 1000000);
    f("platoon_speed_mps", d.platoon_speed_mps);
    f("platoon_time_gap_s", d.platoon_time_gap_s);
  }
};

struct HumanKeys {
  template <class Self, class F>
  static void Fields(Self& h, F& f) {
    f("accel_mps2", h.accel_mps2);
    f("decel_mps2", h.decel_mps2);
    f("tau_s", h.tau_s);
    f("min_gap_m", h.min_gap_m);
    f("length_m", h.length_m);
    f("delta", h.delta);
    f("speed_factor", h.speed_factor);
    f("speed_dev", h.speed_dev);
    f("emission_class", h.emission_class);
  }
};

struct AvKeys {
  template <class Self, class F>
  static void Fields(Self& a, F& f) {
    f.Array("tau_by_gap_s", a.tau_by_gap_s, "needs 3 values (ACC gap settings 0, 1, 2)");
    f("min_target_speed_mps", a.min_target_speed_mps);
    f("probe_speeds_mps", a.probe_speeds_mps);
  }
};

// The config names of HumanNoiseModel, in the enum's order.
const char* HumanNoiseModelName(HumanNoiseModel m) {
  static constexpr const char* kNames[] = {"none", "eidm", "krauss", "accel"};
  return kNames[static_cast<int>(m)];
}

struct HumanNoiseKeys {
  template <class Self, class F>
  static void Fields(Self& n, F& f) {
    f.Choice("model", n.model,
             {HumanNoiseModel::kNone, HumanNoiseModel::kEidm, HumanNoiseModel::kKrauss,
              HumanNoiseModel::kAccel},
             HumanNoiseModelName);
    f("reaction_time_s", n.reaction_time_s);
    f("sigma_gap", n.sigma_gap);
    f("sigma_leader", n.sigma_leader);
    f("sigma_error", n.sigma_error);
    f("estimate_persistence_s", n.estimate_persistence_s);
    f("drive_persistence_s", n.drive_persistence_s);
    f("sigma", n.sigma);
    f("coolness", n.coolness);
    f("action_step_s", n.action_step_s);
  }
};

constexpr const char* kNeedsThreeBands = "needs 3 values (bands 1, 2, 3)";

struct GapOpenerKeys {
  template <class Self, class F>
  static void Fields(Self& q, F& f) {
    f.Choice("reference", q.reference,
             {GapOpenerReferenceMode::kMean, GapOpenerReferenceMode::kBraking},
             GapOpenerReferenceName);
    f("reference_decel_mps2", q.reference_decel_mps2);
    f("reference_lookahead_m", q.reference_lookahead_m);
    f("reference_time_constant_s", q.reference_time_constant_s);
    f("leader_filter_s", q.leader_filter_s);
    f("blend_low_headway_s", q.blend_low_headway_s);
    f("blend_high_headway_s", q.blend_high_headway_s);
    f("time_headway_s", q.time_headway_s);
    f("max_headway_s", q.max_headway_s);
    f("headway_gain_mps_per_s", q.headway_gain_mps_per_s);
    f("leader_gain", q.leader_gain);
    f("accel_mps2", q.accel_mps2);
    f("decel_mps2", q.decel_mps2);
    f("safe_time_constant_s", q.safe_time_constant_s);
    f("safe_min_gap_m", q.safe_min_gap_m);
    f("safe_min_headway_s", q.safe_min_headway_s);
    f("safe_decel_mps2", q.safe_decel_mps2);
    f.Array("standstill_gaps_m", q.standstill_gaps_m, kNeedsThreeBands);
  }
};

struct AvControllerKeys {
  template <class Self, class F>
  static void Fields(Self& c, F& f) {
    f.Choice("mode", c.mode,
             {AvControlMode::kCap, AvControlMode::kFollowerStopper, AvControlMode::kGapOpener},
             AvControlModeName);
    f.Array("standstill_gaps_m", c.standstill_gaps_m, kNeedsThreeBands);
    f.Array("band_decels_mps2", c.band_decels_mps2, kNeedsThreeBands);
    f.Array("band_time_gap_factors", c.band_time_gap_factors, kNeedsThreeBands);
    f("catch_up_speed_mps", c.catch_up_speed_mps);
    f("catch_up_band_m", c.catch_up_band_m);
    f("release_region_m", c.release_region_m);
    f.Table("gap_opener", c.gap_opener, GapOpenerKeys{});
  }
};

struct RampKeys {
  template <class Self, class F>
  static void Fields(Self& r, F& f) {
    f("enabled", r.enabled);
    f("on_length_m", r.on_length_m);
    f("off_length_m", r.off_length_m);
    f("on_flow_veh_per_h", r.on_flow_veh_per_h);
    f("off_share", r.off_share);
  }
};

struct ObservationKeys {
  template <class Self, class F>
  static void Fields(Self& b, F& f) {
    f("interval_s", b.interval_s);
    f("latency_s", b.latency_s);
    f("segment_length_m", b.segment_length_m);
    f("ping_period_s", b.ping_period_s);
    f("pings", b.pings);
  }
};

struct OutputKeys {
  template <class Self, class F>
  static void Fields(Self& p, F& f) {
    f("edie_dx_m", p.edie_dx_m);
    f("edie_dt_s", p.edie_dt_s);
    f("map_dx_m", p.map_dx_m);
    f("map_dt_s", p.map_dt_s);
    f("av_sample_s", p.av_sample_s);
    f("figures", p.figures);
    f.Array("congested_window_s", p.congested_window_s, "needs [start, end] (s)", " values");
    f("av_frame_dx_m", p.av_frame_dx_m);
    f("av_frame_range_m", p.av_frame_range_m);
    f.Choice("energy_model", p.energy_model, {EnergyModel::kHbefa3, EnergyModel::kPfm2019Rav4},
             EnergyModelName);
    f("paper_table", p.paper_table);
  }
};

}  // namespace

MicrosimOptions ParseMicrosimOptions(const io::Config& config) {
  MicrosimOptions o;
  const io::ConfigTable root = config.root();
  io::ReadTable(root, "corridor", o, CorridorKeys{});
  io::ReadTable(root, "sim", o, SimKeys{});
  io::ReadTable(root, "zone", o.zone, ZoneKeys{});
  io::ReadTable(root, "demand", o.demand, DemandKeys{});
  io::ReadTable(root, "human", o.human, HumanKeys{});
  io::ReadTable(root, "av", o.av, AvKeys{});
  io::ReadTable(root, "human_noise", o.human_noise, HumanNoiseKeys{});
  io::ReadTable(root, "av_controller", o.av_controller, AvControllerKeys{});
  io::ReadTable(root, "ramps", o.ramps, RampKeys{});
  io::ReadTable(root, "observation", o.observation, ObservationKeys{});
  io::ReadTable(root, "output", o.output, OutputKeys{});
  // Derived, not read: the zone's free-flow limit is the corridor's, its IDM law the humans'.
  o.zone.speed_limit_mps = o.speed_limit_mps;
  o.zone.idm = HumanEquilibrium(o);
  try {
    o.Validate();
  } catch (const InputError& e) {
    throw InputError(LocateKeyError(config, e.what()));
  }
  return o;
}

std::string NodesXml(const MicrosimOptions& o) {
  std::ostringstream os;
  os << "<nodes>\n"
     << "  <node id=\"n0\" x=\"0\" y=\"0\"/>\n"
     << "  <node id=\"n1\" x=\"" << Num(o.zone.start_m) << "\" y=\"0\"/>\n"
     << "  <node id=\"n2\" x=\"" << Num(o.zone.end_m) << "\" y=\"0\"/>\n"
     << "  <node id=\"n3\" x=\"" << Num(o.length_m) << "\" y=\"0\"/>\n";
  if (o.ramps.enabled) {
    // The ramps run parallel to the corridor, 50 m to its right (their lengths are forced
    // in EdgesXml, so the offset only keeps the drawing apart).
    os << "  <node id=\"r0\" x=\"" << Num(o.zone.start_m - o.ramps.on_length_m)
       << "\" y=\"-50\"/>\n"
       << "  <node id=\"r1\" x=\"" << Num(o.zone.end_m + o.ramps.off_length_m)
       << "\" y=\"-50\"/>\n";
  }
  os << "</nodes>\n";
  return os.str();
}

std::string EdgesXml(const MicrosimOptions& o) {
  std::ostringstream os;
  const std::string v = Num(o.speed_limit_mps);
  const int zone_lanes = o.lanes + (o.ramps.enabled ? 1 : 0);
  auto edge = [&](const char* id, const char* from, const char* to, int lanes, double length) {
    os << "  <edge id=\"" << id << "\" from=\"" << from << "\" to=\"" << to << "\" numLanes=\""
       << lanes << "\" speed=\"" << v << "\" length=\"" << Num(length) << "\"/>\n";
  };
  os << "<edges>\n";
  edge(kEdgeUp, "n0", "n1", o.lanes, o.zone.start_m);
  edge(kEdgeZone, "n1", "n2", zone_lanes, o.zone.length_m());
  edge(kEdgeDown, "n2", "n3", o.lanes, o.length_m - o.zone.end_m);
  if (o.ramps.enabled) {
    edge(kEdgeOnRamp, "r0", "n1", 1, o.ramps.on_length_m);
    edge(kEdgeOffRamp, "n2", "r1", 1, o.ramps.off_length_m);
  }
  os << "</edges>\n";
  return os.str();
}

std::string ConnectionsXml(const MicrosimOptions& o) {
  std::ostringstream os;
  const int shift = o.ramps.enabled ? 1 : 0;  // lane 0 of the zone is the auxiliary lane
  auto con = [&](const char* from, int from_lane, const char* to, int to_lane) {
    os << "  <connection from=\"" << from << "\" to=\"" << to << "\" fromLane=\"" << from_lane
       << "\" toLane=\"" << to_lane << "\"/>\n";
  };
  os << "<connections>\n";
  for (int i = 0; i < o.lanes; ++i) {
    con(kEdgeUp, i, kEdgeZone, i + shift);
    con(kEdgeZone, i + shift, kEdgeDown, i);
  }
  if (o.ramps.enabled) {
    con(kEdgeOnRamp, 0, kEdgeZone, 0);
    con(kEdgeZone, 0, kEdgeOffRamp, 0);
  }
  os << "</connections>\n";
  return os.str();
}

std::string RoutesXml(const MicrosimOptions& o) {
  const DemandOptions& d = o.demand;
  std::ostringstream os;
  os << "<routes>\n";
  // The AV vType starts at the time headway of gap setting 0: uncontrolled, it is a human
  // without the humans' variability (scenario.h).
  os << VTypeXml(kTypeHuman, o.human, o.human.tau_s, 1.0 - d.av_share, "yellow", o.human_noise);
  os << VTypeXml(kTypeAv, o.human, o.av.tau_by_gap_s[0], d.av_share, "red", HumanNoiseOptions{});
  os << "  <vTypeDistribution id=\"mix\" vTypes=\"" << kTypeHuman << " " << kTypeAv << "\"/>\n";
  const std::string through = std::string(kEdgeUp) + " " + kEdgeZone + " " + kEdgeDown;
  const bool ramps = o.ramps.enabled;
  if (ramps) {
    os << "  <routeDistribution id=\"corridor\">\n"
       << "    <route id=\"through\" edges=\"" << through << "\" probability=\""
       << Num(1.0 - o.ramps.off_share) << "\"/>\n"
       << "    <route id=\"exit\" edges=\"" << kEdgeUp << " " << kEdgeZone << " " << kEdgeOffRamp
       << "\" probability=\"" << Num(o.ramps.off_share) << "\"/>\n"
       << "  </routeDistribution>\n"
       << "  <route id=\"merge\" edges=\"" << kEdgeOnRamp << " " << kEdgeZone << " " << kEdgeDown
       << "\"/>\n";
  } else {
    os << "  <route id=\"corridor\" edges=\"" << through << "\"/>\n";
  }
  // One lane: "first"; several: SUMO's "best" (the least occupied of the lanes that suit the
  // route), so the lanes fill evenly.
  const char* lane = o.lanes > 1 ? "best" : "first";
  if (d.platoon) {
    // The closed platoon (scenario.h, DemandOptions::platoon), one <vehicle> each.
    const double v = d.platoon_speed_mps;
    const double headway_s = (d.platoon_time_gap_s * v + o.human.length_m) / v;
    for (int i = 0; i < d.platoon_vehicles; ++i) {
      const double t = i * headway_s;
      if (t >= o.duration_s) break;
      os << "  <vehicle id=\"p" << i << "\" type=\"mix\" route=\"corridor\" depart=\"" << Num(t)
         << "\" departLane=\"" << lane << "\" departPos=\"base\" departSpeed=\"" << Num(v)
         << "\"/>\n";
    }
    os << "</routes>\n";
    return os.str();
  }
  int k = 0;
  for (double a = 0.0; a < o.duration_s - 1e-9; a += d.piece_s, ++k) {
    const double b = std::min(o.duration_s, a + d.piece_s);
    const double q = d.MeanFlow(a, b);
    if (q > 0.0) FlowXml(os, "f" + std::to_string(k), "corridor", a, b, q, d.poisson, lane);
    if (!ramps) continue;
    // Mean of the linear on-ramp demand over the piece (trapezoids at 1 s, exact enough for
    // knots on whole seconds).
    double area = 0.0;
    const int n = std::max(1, static_cast<int>(std::ceil(b - a)));
    for (int i = 0; i < n; ++i) {
      const double t0 = a + (b - a) * i / n, t1 = a + (b - a) * (i + 1) / n;
      area += 0.5 * (o.ramps.OnFlowAt(d.times_s, t0) + o.ramps.OnFlowAt(d.times_s, t1)) * (t1 - t0);
    }
    const double qr = area / (b - a);
    if (qr > 0.0) FlowXml(os, "r" + std::to_string(k), "merge", a, b, qr, d.poisson, "0");
  }
  os << "</routes>\n";
  return os.str();
}

ScenarioFiles WriteScenarioFiles(const MicrosimOptions& o, const std::string& dir) {
  const std::string nod = dir + "/corridor.nod.xml", edg = dir + "/corridor.edg.xml",
                    con = dir + "/corridor.con.xml";
  ScenarioFiles f;
  f.net_xml = dir + "/corridor.net.xml";
  f.routes_xml = dir + "/corridor.rou.xml";
  WriteText(nod, NodesXml(o));
  WriteText(edg, EdgesXml(o));
  WriteText(con, ConnectionsXml(o));
  WriteText(f.routes_xml, RoutesXml(o));
  const std::string log = dir + "/netconvert.log";
  std::vector<std::string> args = {o.netconvert, "--node-files",        nod,    "--edge-files",
                                   edg,          "--connection-files",  con,    "--output-file",
                                   f.net_xml,    "--no-internal-links", "true", "--no-turnarounds",
                                   "true",       "--no-warnings",       "true"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, o.netconvert.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0)
    throw std::runtime_error("cannot run '" + o.netconvert +
                             "' (SUMO's netconvert; Debian package sumo): " + std::strerror(rc));
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error("netconvert failed on " + edg + ":\n" + Slurp(log));
  return f;
}

}  // namespace vsl::microsim
