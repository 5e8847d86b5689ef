#include "src/microsim/microsim.h"

#include <libsumo/libsumo.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace vsl::microsim {
namespace {

bool g_running = false;  // libsumo: one simulation per process

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// True when a multiple of `period` lies in (t - dt, t] (the step that ends at t samples).
bool Crosses(double t, double dt, double period) {
  return std::floor(t / period + 1e-9) > std::floor((t - dt) / period + 1e-9);
}

}  // namespace

double TargetProfile::SpeedAt(double x) const {
  if (x <= x_m.front()) return speed_mps.front();
  if (x >= x_m.back()) return speed_mps.back();
  const std::size_t j =
      static_cast<std::size_t>(std::upper_bound(x_m.begin(), x_m.end(), x) - x_m.begin());
  const double s = (x - x_m[j - 1]) / (x_m[j] - x_m[j - 1]);
  return speed_mps[j - 1] + s * (speed_mps[j] - speed_mps[j - 1]);
}

int TargetProfile::GapAt(double x) const {
  if (x <= x_m.front()) return max_headway.front();
  const std::size_t j =
      static_cast<std::size_t>(std::upper_bound(x_m.begin(), x_m.end(), x) - x_m.begin());
  return max_headway[j - 1];
}

void TargetProfile::Validate() const {
  if (x_m.empty() || speed_mps.size() != x_m.size() || max_headway.size() != x_m.size())
    throw std::invalid_argument("target profile: empty or sizes differ");
  for (std::size_t i = 0; i < x_m.size(); ++i) {
    if (!std::isfinite(x_m[i]) || (i > 0 && !(x_m[i] > x_m[i - 1])))
      throw std::invalid_argument("target profile: grid not strictly increasing");
    if (!(std::isfinite(speed_mps[i]) && speed_mps[i] >= 0.0))
      throw std::invalid_argument("target profile: speed not finite and >= 0");
    if (max_headway[i] < 0 || max_headway[i] > 2)
      throw std::invalid_argument("target profile: max_headway not 0, 1 or 2");
  }
}

Microsim::Microsim(const MicrosimOptions& opts, int64_t seed, const std::string& work_dir)
    : opts_(opts) {
  if (g_running) throw std::logic_error("libsumo runs one simulation per process");
  opts_.zone.speed_limit_mps = opts_.speed_limit_mps;
  opts_.Validate();
  dt_ = opts_.step_length_s;
  const OutputOptions& out = opts_.output;
  const double L = opts_.length_m, T = opts_.duration_s;
  edie_ = EdieGrid(0.0, L, out.edie_dx_m, 0.0, T, out.edie_dt_s);
  map_ = EdieGrid(0.0, L, out.map_dx_m, 0.0, T, out.map_dt_s);
  segments_ =
      EdieGrid(0.0, L, opts_.observation.segment_length_m, 0.0, T, opts_.observation.interval_s);
  const ScenarioFiles files = WriteScenarioFiles(opts_, work_dir);
  std::vector<std::string> cmd = {
      "sumo", "--net-file", files.net_xml, "--route-files", files.routes_xml, "--begin", "0",
      "--end", Num(T), "--step-length", Num(dt_), "--step-method.ballistic",
      opts_.ballistic ? "true" : "false", "--seed", std::to_string(seed), "--random", "false",
      // Vehicles are never removed: no teleports, demand waits for insertion (SUMO's
      // insertion queue is the point queue of DESIGN.md section 3).
      "--time-to-teleport", "-1", "--max-depart-delay", "-1", "--no-step-log", "true",
      "--no-warnings", "true", "--duration-log.disable", "true", "--log", work_dir + "/sumo.log"};
  libsumo::Simulation::start(cmd);
  g_running = true;
  try {
    const double lens[3] = {libsumo::Lane::getLength(std::string(kEdgeUp) + "_0"),
                            libsumo::Lane::getLength(std::string(kEdgeZone) + "_0"),
                            libsumo::Lane::getLength(std::string(kEdgeDown) + "_0")};
    const double want[3] = {opts_.zone.start_m, opts_.zone.length_m(),
                            opts_.length_m - opts_.zone.end_m};
    for (int i = 0; i < 3; ++i)
      if (std::fabs(lens[i] - want[i]) > 0.01)
        throw std::runtime_error("netconvert built an edge of length " + Num(lens[i]) +
                                 " m instead of " + Num(want[i]) + " m");
  } catch (...) {
    libsumo::Simulation::close();
    g_running = false;
    throw;
  }
}

Microsim::~Microsim() {
  if (g_running) {
    try {
      libsumo::Simulation::close();
    } catch (...) {
    }
    g_running = false;
  }
}

double Microsim::Position(const std::string& id) const {
  const std::string road = libsumo::Vehicle::getRoadID(id);
  const double p = libsumo::Vehicle::getLanePosition(id);
  if (road == kEdgeUp) return p;
  if (road == kEdgeZone) return opts_.zone.start_m + p;
  if (road == kEdgeDown) return opts_.zone.end_m + p;
  return std::numeric_limits<double>::quiet_NaN();
}

void Microsim::SetTargets(TargetProfile p) {
  p.Validate();
  targets_ = std::move(p);
  has_targets_ = true;
  control_dirty_ = true;
}

void Microsim::ClearTargets() {
  if (!has_targets_) return;
  has_targets_ = false;
  control_dirty_ = true;
}

void Microsim::ControlAvs() {
  if (!has_targets_ && !control_dirty_) return;
  const double vtype_speed = libsumo::VehicleType::getMaxSpeed(kTypeAv);
  for (const std::string& id : av_ids_) {
    auto it = vehicles_.find(id);
    if (it == vehicles_.end()) continue;  // left the road
    Vehicle& v = it->second;
    double speed = vtype_speed;
    int gap = 0;
    if (has_targets_) {
      speed = std::max(opts_.av.min_target_speed_mps, targets_.SpeedAt(v.x));
      gap = targets_.GapAt(v.x);
    }
    if (std::fabs(speed - v.set_speed) > 1e-3) {
      libsumo::Vehicle::setMaxSpeed(id, speed);
      v.set_speed = speed;
      ++counts_.control_calls;
    }
    if (gap != v.set_gap) {
      libsumo::Vehicle::setTau(id, opts_.av.tau_by_gap_s[static_cast<std::size_t>(gap)]);
      v.set_gap = gap;
      ++counts_.control_calls;
    }
  }
  control_dirty_ = false;
}

void Microsim::Step() {
  if (done()) return;
  // 1. Zone law from the vehicles on the zone now (paper: "at each time step").
  const int n = libsumo::Edge::getLastStepVehicleNumber(kEdgeZone);
  const double limit = opts_.zone.SpeedLimit(n);
  libsumo::Edge::setMaxSpeed(kEdgeZone, limit);
  zone_.t_s.push_back(time_s_);
  zone_.vehicles.push_back(n);
  zone_.speed_limit_mps.push_back(limit);

  // 2. One SUMO step.
  libsumo::Simulation::step();
  ++step_;
  time_s_ = libsumo::Simulation::getTime();
  const double t = time_s_, t_mid = t - 0.5 * dt_;

  // 3. Sample every vehicle.
  const bool ping = opts_.observation.pings && Crosses(t, dt_, opts_.observation.ping_period_s);
  const bool frame = Crosses(t, dt_, opts_.output.av_sample_s);
  if (frame) av_frame_t_.push_back(t);
  const double z_end = opts_.zone.end_m;
  for (const std::string& id : libsumo::Vehicle::getIDList()) {
    auto [it, inserted] = vehicles_.try_emplace(id);
    Vehicle& v = it->second;
    const double speed = libsumo::Vehicle::getSpeed(id);
    double x = Position(id);
    if (!std::isfinite(x)) x = v.x;  // not on an edge (cannot happen without internal links)
    double dist;
    if (inserted) {
      ++counts_.departed;
      v.is_av = libsumo::Vehicle::getTypeID(id) == kTypeAv;
      if (v.is_av) {
        v.av_index = static_cast<int>(av_ids_.size());
        av_ids_.push_back(id);
        ++counts_.avs;
      }
      dist = std::min(x, speed * dt_);  // inserted during this step
    } else {
      dist = std::max(0.0, x - v.x);
      if (v.x < z_end && x >= z_end) metrics_.AddCrossing();
    }
    v.x = x;
    v.seen = step_;
    metrics_.AddSample(speed, dist, dt_, libsumo::Vehicle::getFuelConsumption(id));
    const double x_mid = x - 0.5 * dist;
    edie_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    map_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    segments_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    if (v.is_av) {
      if (ping) pings_.push_back({id, t, x, speed});
      if (frame)
        av_samples_.push_back({static_cast<uint32_t>(av_frame_t_.size() - 1),
                               static_cast<uint32_t>(v.av_index), x, speed});
    }
  }
  // Vehicles that left the network in this step.
  for (const std::string& id : libsumo::Simulation::getArrivedIDList()) {
    vehicles_.erase(id);
    ++counts_.arrived;
  }
  if (Crosses(t, dt_, opts_.observation.interval_s) || done()) {
    const int64_t pending = static_cast<int64_t>(libsumo::Simulation::getPendingVehicles().size());
    counts_.pending_max = std::max(counts_.pending_max, pending);
    counts_.pending_end = pending;
  }
  // 4. AV control for the next step.
  ControlAvs();
}

void Microsim::SegmentSpeeds(double t_end, std::vector<double>* centres,
                             std::vector<double>* speeds) const {
  const double I = opts_.observation.interval_s;
  const double r = t_end / I;
  if (!(t_end > 0.0) || std::fabs(r - std::round(r)) > 1e-9 || t_end > time_s_ + 1e-9)
    throw std::invalid_argument(
        "SegmentSpeeds: t_end must be a multiple of the interval, "
        "elapsed already");
  const std::size_t it = static_cast<std::size_t>(std::llround(r)) - 1;
  *centres = segments_.XCentres();
  speeds->resize(centres->size());
  for (std::size_t ix = 0; ix < centres->size(); ++ix) {
    const double tt = segments_.Time(it, ix);
    (*speeds)[ix] = tt > 0.0 ? segments_.Distance(it, ix) / tt : opts_.speed_limit_mps;
  }
}

std::vector<AvPing> Microsim::Pings(double t0, double t1) const {
  std::vector<AvPing> out;
  for (const AvPing& p : pings_)
    if (p.time_s > t0 && p.time_s <= t1) out.push_back(p);
  return out;
}

AvTracks Microsim::av_tracks() const {
  AvTracks r;
  r.t_s = av_frame_t_;
  r.avs = av_ids_.size();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.position_m.assign(r.t_s.size() * r.avs, nan);
  r.speed_mps.assign(r.t_s.size() * r.avs, nan);
  for (const AvSample& s : av_samples_) {
    r.position_m[s.frame * r.avs + s.av] = s.x;
    r.speed_mps[s.frame * r.avs + s.av] = s.v;
  }
  return r;
}

}  // namespace vsl::microsim
