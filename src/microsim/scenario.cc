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

MicrosimOptions ParseMicrosimOptions(const io::Config& config) {
  MicrosimOptions o;
  const io::ConfigTable root = config.root();
  if (auto t = root.GetTable("corridor")) {
    o.length_m = t->GetDouble("length_m", o.length_m);
    o.speed_limit_mps = t->GetDouble("speed_limit_mps", o.speed_limit_mps);
    o.lanes = static_cast<int>(
        t->CheckRange("lanes", static_cast<double>(t->GetInt("lanes", o.lanes)), 1, 8));
  }
  if (auto t = root.GetTable("sim")) {
    o.step_length_s = t->GetDouble("step_length_s", o.step_length_s);
    o.ballistic = t->GetBool("ballistic", o.ballistic);
    o.duration_s = t->GetDouble("duration_s", o.duration_s);
    o.netconvert = t->GetString("netconvert", o.netconvert);
  }
  o.zone.speed_limit_mps = o.speed_limit_mps;
  if (auto t = root.GetTable("zone")) {
    ZoneLaw& z = o.zone;
    z.start_m = t->GetDouble("start_m", z.start_m);
    z.end_m = t->GetDouble("end_m", z.end_m);
    z.onset_density_veh_per_m = t->GetDouble("onset_density_veh_per_m", z.onset_density_veh_per_m);
    z.full_density_veh_per_m = t->GetDouble("full_density_veh_per_m", z.full_density_veh_per_m);
    z.congested_speed_limit_mps =
        t->GetDouble("congested_speed_limit_mps", z.congested_speed_limit_mps);
    const std::string law = t->GetString("law", ZoneLawKindName(z.kind));
    if (!ParseZoneLawKind(law, &z.kind))
      t->Fail("law", "expected \"piecewise_linear\" or \"idm_equilibrium\", got \"" + law + "\"");
    z.coefficient = t->GetDouble("coefficient", z.coefficient);
    z.forced_decel_mps2 = t->GetDouble("forced_decel_mps2", z.forced_decel_mps2);
    z.avs_controlled = t->GetBool("avs_controlled", z.avs_controlled);
  }
  if (auto t = root.GetTable("demand")) {
    DemandOptions& d = o.demand;
    d.times_s = t->GetDoubleArray("times_s", d.times_s);
    d.flow_veh_per_h = t->GetDoubleArray("flow_veh_per_h", d.flow_veh_per_h);
    d.piece_s = t->GetDouble("piece_s", d.piece_s);
    d.av_share = t->GetDouble("av_share", d.av_share);
    const std::string arr = t->GetString("arrivals", d.poisson ? "poisson" : "uniform");
    if (arr != "poisson" && arr != "uniform")
      t->Fail("arrivals", "expected \"poisson\" or \"uniform\", got \"" + arr + "\"");
    d.poisson = arr == "poisson";
    const std::string mode = t->GetString("mode", d.platoon ? "platoon" : "flow");
    if (mode != "flow" && mode != "platoon")
      t->Fail("mode", "expected \"flow\" or \"platoon\", got \"" + mode + "\"");
    d.platoon = mode == "platoon";
    d.platoon_vehicles = static_cast<int>(t->CheckRange(
        "platoon_vehicles", static_cast<double>(t->GetInt("platoon_vehicles", d.platoon_vehicles)),
        1, 1000000));
    d.platoon_speed_mps = t->GetDouble("platoon_speed_mps", d.platoon_speed_mps);
    d.platoon_time_gap_s = t->GetDouble("platoon_time_gap_s", d.platoon_time_gap_s);
  }
  if (auto t = root.GetTable("human")) {
    IdmDriver& h = o.human;
    h.accel_mps2 = t->GetDouble("accel_mps2", h.accel_mps2);
    h.decel_mps2 = t->GetDouble("decel_mps2", h.decel_mps2);
    h.tau_s = t->GetDouble("tau_s", h.tau_s);
    h.min_gap_m = t->GetDouble("min_gap_m", h.min_gap_m);
    h.length_m = t->GetDouble("length_m", h.length_m);
    h.delta = t->GetDouble("delta", h.delta);
    h.speed_factor = t->GetDouble("speed_factor", h.speed_factor);
    h.speed_dev = t->GetDouble("speed_dev", h.speed_dev);
    h.emission_class = t->GetString("emission_class", h.emission_class);
  }
  o.zone.idm = HumanEquilibrium(o);
  if (auto t = root.GetTable("av")) {
    if (t->Has("tau_by_gap_s")) {
      const std::vector<double> v = t->GetDoubleArray("tau_by_gap_s");
      if (v.size() != 3)
        t->Fail("tau_by_gap_s",
                "needs 3 values (ACC gap settings 0, 1, 2), got " + std::to_string(v.size()));
      std::copy(v.begin(), v.end(), o.av.tau_by_gap_s.begin());
    }
    o.av.min_target_speed_mps = t->GetDouble("min_target_speed_mps", o.av.min_target_speed_mps);
    o.av.probe_speeds_mps = t->GetDoubleArray("probe_speeds_mps", o.av.probe_speeds_mps);
  }
  if (auto t = root.GetTable("human_noise")) {
    HumanNoiseOptions& n = o.human_noise;
    const std::string m = t->GetString("model", "none");
    if (m == "none")
      n.model = HumanNoiseModel::kNone;
    else if (m == "eidm")
      n.model = HumanNoiseModel::kEidm;
    else if (m == "krauss")
      n.model = HumanNoiseModel::kKrauss;
    else if (m == "accel")
      n.model = HumanNoiseModel::kAccel;
    else
      t->Fail("model", "expected \"none\", \"eidm\", \"krauss\" or \"accel\", got \"" + m + "\"");
    n.reaction_time_s = t->GetDouble("reaction_time_s", n.reaction_time_s);
    n.sigma_gap = t->GetDouble("sigma_gap", n.sigma_gap);
    n.sigma_leader = t->GetDouble("sigma_leader", n.sigma_leader);
    n.sigma_error = t->GetDouble("sigma_error", n.sigma_error);
    n.estimate_persistence_s = t->GetDouble("estimate_persistence_s", n.estimate_persistence_s);
    n.drive_persistence_s = t->GetDouble("drive_persistence_s", n.drive_persistence_s);
    n.sigma = t->GetDouble("sigma", n.sigma);
    n.coolness = t->GetDouble("coolness", n.coolness);
    n.action_step_s = t->GetDouble("action_step_s", n.action_step_s);
  }
  if (auto t = root.GetTable("av_controller")) {
    VehicleControllerOptions& c = o.av_controller;
    const std::string m = t->GetString("mode", AvControlModeName(c.mode));
    if (!ParseAvControlMode(m, &c.mode))
      t->Fail("mode",
              "expected \"cap\", \"follower_stopper\" or \"gap_opener\", got \"" + m + "\"");
    auto three = [&](const char* key, std::array<double, 3>* out) {
      if (!t->Has(key)) return;
      const std::vector<double> v = t->GetDoubleArray(key);
      if (v.size() != 3)
        t->Fail(key, "needs 3 values (bands 1, 2, 3), got " + std::to_string(v.size()));
      std::copy(v.begin(), v.end(), out->begin());
    };
    three("standstill_gaps_m", &c.standstill_gaps_m);
    three("band_decels_mps2", &c.band_decels_mps2);
    three("band_time_gap_factors", &c.band_time_gap_factors);
    c.catch_up_speed_mps = t->GetDouble("catch_up_speed_mps", c.catch_up_speed_mps);
    c.catch_up_band_m = t->GetDouble("catch_up_band_m", c.catch_up_band_m);
    c.release_region_m = t->GetDoubleArray("release_region_m", c.release_region_m);
    if (auto g = t->GetTable("gap_opener")) {
      GapOpenerOptions& q = c.gap_opener;
      const std::string ref = g->GetString("reference", GapOpenerReferenceName(q.reference));
      if (!ParseGapOpenerReference(ref, &q.reference))
        g->Fail("reference", "expected \"mean\" or \"braking\", got \"" + ref + "\"");
      q.reference_decel_mps2 = g->GetDouble("reference_decel_mps2", q.reference_decel_mps2);
      q.reference_lookahead_m = g->GetDoubleArray("reference_lookahead_m", q.reference_lookahead_m);
      q.reference_time_constant_s =
          g->GetDouble("reference_time_constant_s", q.reference_time_constant_s);
      q.leader_filter_s = g->GetDouble("leader_filter_s", q.leader_filter_s);
      q.blend_low_headway_s = g->GetDouble("blend_low_headway_s", q.blend_low_headway_s);
      q.blend_high_headway_s = g->GetDouble("blend_high_headway_s", q.blend_high_headway_s);
      q.time_headway_s = g->GetDouble("time_headway_s", q.time_headway_s);
      q.max_headway_s = g->GetDouble("max_headway_s", q.max_headway_s);
      q.headway_gain_mps_per_s = g->GetDouble("headway_gain_mps_per_s", q.headway_gain_mps_per_s);
      q.leader_gain = g->GetDouble("leader_gain", q.leader_gain);
      q.accel_mps2 = g->GetDouble("accel_mps2", q.accel_mps2);
      q.decel_mps2 = g->GetDouble("decel_mps2", q.decel_mps2);
      q.safe_time_constant_s = g->GetDouble("safe_time_constant_s", q.safe_time_constant_s);
      q.safe_min_gap_m = g->GetDouble("safe_min_gap_m", q.safe_min_gap_m);
      q.safe_min_headway_s = g->GetDouble("safe_min_headway_s", q.safe_min_headway_s);
      q.safe_decel_mps2 = g->GetDouble("safe_decel_mps2", q.safe_decel_mps2);
      if (g->Has("standstill_gaps_m")) {
        const std::vector<double> v = g->GetDoubleArray("standstill_gaps_m");
        if (v.size() != 3)
          g->Fail("standstill_gaps_m",
                  "needs 3 values (bands 1, 2, 3), got " + std::to_string(v.size()));
        std::copy(v.begin(), v.end(), q.standstill_gaps_m.begin());
      }
    }
  }
  if (auto t = root.GetTable("ramps")) {
    RampOptions& r = o.ramps;
    r.enabled = t->GetBool("enabled", r.enabled);
    r.on_length_m = t->GetDouble("on_length_m", r.on_length_m);
    r.off_length_m = t->GetDouble("off_length_m", r.off_length_m);
    r.on_flow_veh_per_h = t->GetDoubleArray("on_flow_veh_per_h", r.on_flow_veh_per_h);
    r.off_share = t->GetDouble("off_share", r.off_share);
  }
  if (auto t = root.GetTable("observation")) {
    ObservationOptions& b = o.observation;
    b.interval_s = t->GetDouble("interval_s", b.interval_s);
    b.latency_s = t->GetDouble("latency_s", b.latency_s);
    b.segment_length_m = t->GetDouble("segment_length_m", b.segment_length_m);
    b.ping_period_s = t->GetDouble("ping_period_s", b.ping_period_s);
    b.pings = t->GetBool("pings", b.pings);
  }
  if (auto t = root.GetTable("output")) {
    OutputOptions& p = o.output;
    p.edie_dx_m = t->GetDouble("edie_dx_m", p.edie_dx_m);
    p.edie_dt_s = t->GetDouble("edie_dt_s", p.edie_dt_s);
    p.map_dx_m = t->GetDouble("map_dx_m", p.map_dx_m);
    p.map_dt_s = t->GetDouble("map_dt_s", p.map_dt_s);
    p.av_sample_s = t->GetDouble("av_sample_s", p.av_sample_s);
    p.figures = t->GetBool("figures", p.figures);
    if (t->Has("congested_window_s")) {
      const std::vector<double> w = t->GetDoubleArray("congested_window_s");
      if (w.size() != 2)
        t->Fail("congested_window_s",
                "needs [start, end] (s), got " + std::to_string(w.size()) + " values");
      p.congested_window_s = {w[0], w[1]};
    }
    p.av_frame_dx_m = t->GetDouble("av_frame_dx_m", p.av_frame_dx_m);
    p.av_frame_range_m = t->GetDouble("av_frame_range_m", p.av_frame_range_m);
    const std::string em = t->GetString("energy_model", EnergyModelName(p.energy_model));
    if (!ParseEnergyModel(em, &p.energy_model))
      t->Fail("energy_model", "expected \"hbefa3\" or \"pfm2019rav4\", got \"" + em + "\"");
    p.paper_table = t->GetBool("paper_table", p.paper_table);
  }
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
