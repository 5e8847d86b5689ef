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

#include "src/model/input_error.h"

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

std::string VTypeXml(const char* id, const IdmDriver& d, double tau, double probability,
                     const char* color) {
  std::ostringstream os;
  os << "  <vType id=\"" << id << "\" vClass=\"passenger\" carFollowModel=\"IDM\" accel=\""
     << Num(d.accel_mps2) << "\" decel=\"" << Num(d.decel_mps2) << "\" emergencyDecel=\"9\""
     << " tau=\"" << Num(tau) << "\" minGap=\"" << Num(d.min_gap_m) << "\" length=\""
     << Num(d.length_m) << "\" delta=\"" << Num(d.delta) << "\" speedFactor=\""
     << Num(d.speed_factor) << "\" speedDev=\"" << Num(d.speed_dev) << "\" emissionClass=\""
     << d.emission_class << "\" probability=\"" << Num(probability) << "\" color=\"" << color
     << "\"/>\n";
  return os.str();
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
}

double DemandOptions::FlowAt(double t) const {
  if (t <= times_s.front()) return flow_veh_per_h.front();
  if (t >= times_s.back()) return flow_veh_per_h.back();
  const std::size_t j = static_cast<std::size_t>(
      std::upper_bound(times_s.begin(), times_s.end(), t) - times_s.begin());
  const double s = (t - times_s[j - 1]) / (times_s[j] - times_s[j - 1]);
  return flow_veh_per_h[j - 1] + s * (flow_veh_per_h[j] - flow_veh_per_h[j - 1]);
}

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
}

void OutputOptions::Validate(const std::string& prefix) const {
  Positive(prefix, "edie_dx_m", edie_dx_m);
  Positive(prefix, "edie_dt_s", edie_dt_s);
  Positive(prefix, "map_dx_m", map_dx_m);
  Positive(prefix, "map_dt_s", map_dt_s);
  Positive(prefix, "av_sample_s", av_sample_s);
}

void MicrosimOptions::Validate() const {
  Positive("corridor", "length_m", length_m);
  Positive("corridor", "speed_limit_mps", speed_limit_mps);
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
  av.Validate("av");
  observation.Validate("observation");
  const double k = observation.interval_s / step_length_s;
  if (std::fabs(k - std::round(k)) > 1e-9)
    Fail("observation", "interval_s", observation.interval_s,
         "must be a multiple of sim.step_length_s = " + FormatValue(step_length_s));
  output.Validate("output");
}

MicrosimOptions ParseMicrosimOptions(const io::Config& config) {
  MicrosimOptions o;
  const io::ConfigTable root = config.root();
  if (auto t = root.GetTable("corridor")) {
    o.length_m = t->GetDouble("length_m", o.length_m);
    o.speed_limit_mps = t->GetDouble("speed_limit_mps", o.speed_limit_mps);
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
  if (auto t = root.GetTable("av")) {
    if (t->Has("tau_by_gap_s")) {
      const std::vector<double> v = t->GetDoubleArray("tau_by_gap_s");
      if (v.size() != 3)
        t->Fail("tau_by_gap_s",
                "needs 3 values (ACC gap settings 0, 1, 2), got " + std::to_string(v.size()));
      std::copy(v.begin(), v.end(), o.av.tau_by_gap_s.begin());
    }
    o.av.min_target_speed_mps = t->GetDouble("min_target_speed_mps", o.av.min_target_speed_mps);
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
  }
  try {
    o.Validate();
  } catch (const InputError& e) {
    throw InputError(config.source_name() + ": " + e.what());
  }
  return o;
}

std::string NodesXml(const MicrosimOptions& o) {
  std::ostringstream os;
  os << "<nodes>\n"
     << "  <node id=\"n0\" x=\"0\" y=\"0\"/>\n"
     << "  <node id=\"n1\" x=\"" << Num(o.zone.start_m) << "\" y=\"0\"/>\n"
     << "  <node id=\"n2\" x=\"" << Num(o.zone.end_m) << "\" y=\"0\"/>\n"
     << "  <node id=\"n3\" x=\"" << Num(o.length_m) << "\" y=\"0\"/>\n"
     << "</nodes>\n";
  return os.str();
}

std::string EdgesXml(const MicrosimOptions& o) {
  std::ostringstream os;
  const std::string v = Num(o.speed_limit_mps);
  os << "<edges>\n"
     << "  <edge id=\"" << kEdgeUp << "\" from=\"n0\" to=\"n1\" numLanes=\"1\" speed=\"" << v
     << "\"/>\n"
     << "  <edge id=\"" << kEdgeZone << "\" from=\"n1\" to=\"n2\" numLanes=\"1\" speed=\"" << v
     << "\"/>\n"
     << "  <edge id=\"" << kEdgeDown << "\" from=\"n2\" to=\"n3\" numLanes=\"1\" speed=\"" << v
     << "\"/>\n"
     << "</edges>\n";
  return os.str();
}

std::string RoutesXml(const MicrosimOptions& o) {
  const DemandOptions& d = o.demand;
  std::ostringstream os;
  os << "<routes>\n";
  // The AV vType starts at the time headway of gap setting 0: uncontrolled, it is a human.
  os << VTypeXml(kTypeHuman, o.human, o.human.tau_s, 1.0 - d.av_share, "yellow");
  os << VTypeXml(kTypeAv, o.human, o.av.tau_by_gap_s[0], d.av_share, "red");
  os << "  <vTypeDistribution id=\"mix\" vTypes=\"" << kTypeHuman << " " << kTypeAv << "\"/>\n";
  os << "  <route id=\"corridor\" edges=\"" << kEdgeUp << " " << kEdgeZone << " " << kEdgeDown
     << "\"/>\n";
  int k = 0;
  for (double a = 0.0; a < o.duration_s - 1e-9; a += d.piece_s, ++k) {
    const double b = std::min(o.duration_s, a + d.piece_s);
    const double q = d.MeanFlow(a, b);
    if (q <= 0.0) continue;
    os << "  <flow id=\"f" << k << "\" type=\"mix\" route=\"corridor\" begin=\"" << Num(a)
       << "\" end=\"" << Num(b) << "\" ";
    if (d.poisson)
      os << "period=\"exp(" << Num(q / 3600.0) << ")\"";
    else
      os << "vehsPerHour=\"" << Num(q) << "\"";
    os << " departLane=\"first\" departPos=\"base\" departSpeed=\"desired\"/>\n";
  }
  os << "</routes>\n";
  return os.str();
}

ScenarioFiles WriteScenarioFiles(const MicrosimOptions& o, const std::string& dir) {
  const std::string nod = dir + "/corridor.nod.xml", edg = dir + "/corridor.edg.xml";
  ScenarioFiles f;
  f.net_xml = dir + "/corridor.net.xml";
  f.routes_xml = dir + "/corridor.rou.xml";
  WriteText(nod, NodesXml(o));
  WriteText(edg, EdgesXml(o));
  WriteText(f.routes_xml, RoutesXml(o));
  const std::string log = dir + "/netconvert.log";
  std::vector<std::string> args = {
      o.netconvert, "--node-files",        nod,    "--edge-files",     edg,    "--output-file",
      f.net_xml,    "--no-internal-links", "true", "--no-turnarounds", "true", "--no-warnings",
      "true"};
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
