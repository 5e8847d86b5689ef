#include "src/microsim/microsim.h"

#include <libsumo/libsumo.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <utility>

namespace vsl::microsim {
namespace {

bool g_running = false;  // libsumo: one simulation per process

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// SUMO's halting speed (Lane::getLastStepHaltingNumber counts vehicles below it), for the
// halted count and the standstill snapshot alike.
constexpr double kHaltingSpeedMps = 0.1;

// How far a forced vehicle in the IDM-equilibrium zone looks for its leader (m): beyond
// 200 m the IDM's interaction term is negligible at the corridor speeds (s* / s < 0.25 at
// 33 m/s, T = 1 s).
constexpr double kZoneLeaderLookaheadM = 200.0;

// True when a multiple of `period` lies in (t - dt, t] (the step that ends at t samples).
bool Crosses(double t, double dt, double period) {
  return std::floor(t / period + 1e-9) > std::floor((t - dt) / period + 1e-9);
}

// True when SUMO's lane-change model (LC2013) wants a route-following lane change for the
// vehicle (its lane does not continue its route; header comment, "Mandatory lane
// changes"): LCA_STRATEGIC with the direction's LCA_RIGHT / LCA_LEFT in the model's own
// state of the last step (Vehicle::getLaneChangeState, the state without TraCI), whether
// blocked or not. The LCA_* values are SUMO's (SUMOXMLDefinitions.h), not in libsumo's headers.
bool WantsStrategicChange(const std::string& id) {
  constexpr int kLeft = 1 << 1, kRight = 1 << 2, kStrategic = 1 << 3;
  const int right = libsumo::Vehicle::getLaneChangeState(id, -1).first;
  const int left = libsumo::Vehicle::getLaneChangeState(id, 1).first;
  return ((right & kStrategic) && (right & kRight)) || ((left & kStrategic) && (left & kLeft));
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
    : opts_(opts), noise_rng_(static_cast<uint64_t>(seed) * 0x9E3779B97F4A7C15ULL + 1) {
  if (g_running) throw std::logic_error("libsumo runs one simulation per process");
  opts_.zone.speed_limit_mps = opts_.speed_limit_mps;
  opts_.zone.lanes = opts_.lanes;
  opts_.zone.idm = HumanEquilibrium(opts_);
  opts_.Validate();
  dt_ = opts_.step_length_s;
  lower_layer_ = GapOpenerLowerLayer(opts_.av_controller);
  const OutputOptions& out = opts_.output;
  const double L = opts_.length_m, T = opts_.duration_s;
  edie_ = EdieGrid(0.0, L, out.edie_dx_m, 0.0, T, out.edie_dt_s);
  map_ = EdieGrid(0.0, L, out.map_dx_m, 0.0, T, out.map_dt_s);
  segments_ =
      EdieGrid(0.0, L, opts_.observation.segment_length_m, 0.0, T, opts_.observation.interval_s);
  frame_nxi_ =
      static_cast<std::size_t>(std::llround(2.0 * out.av_frame_range_m / out.av_frame_dx_m));
  metrics_.SetCongestedWindow(out.congested_window_s[0], out.congested_window_s[1]);
  metrics_.SetEnergyModel(out.energy_model);
  zone_peak_ = opts_.zone.FluxPeak();
  const ScenarioFiles files = WriteScenarioFiles(opts_, work_dir);
  std::vector<std::string> cmd = {
      "sumo", "--net-file", files.net_xml, "--route-files", files.routes_xml, "--begin", "0",
      "--end", Num(T), "--step-length", Num(dt_), "--step-method.ballistic",
      opts_.ballistic ? "true" : "false", "--seed", std::to_string(seed), "--random", "false",
      // Vehicles are never removed: no teleports, demand waits for insertion (SUMO's
      // insertion queue is the point queue of DESIGN.md section 3).
      "--time-to-teleport", "-1", "--max-depart-delay", "-1", "--collision.action", "warn",
      "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true", "--log",
      work_dir + "/sumo.log"};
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
    const int zone_lanes = opts_.lanes + (opts_.ramps.enabled ? 1 : 0);
    if (libsumo::Edge::getLaneNumber(kEdgeZone) != zone_lanes ||
        libsumo::Edge::getLaneNumber(kEdgeUp) != opts_.lanes)
      throw std::runtime_error("netconvert built " +
                               std::to_string(libsumo::Edge::getLaneNumber(kEdgeUp)) +
                               " lanes instead of " + std::to_string(opts_.lanes));
    std::vector<std::string> edges = {kEdgeUp, kEdgeZone, kEdgeDown};
    if (opts_.ramps.enabled) edges.insert(edges.end(), {kEdgeOnRamp, kEdgeOffRamp});
    for (const std::string& e : edges) {
      const int n = libsumo::Edge::getLaneNumber(e);
      for (int i = 0; i < n; ++i) lanes_.lane_ids.push_back(e + "_" + std::to_string(i));
    }
    const std::size_t bins = static_cast<std::size_t>(std::ceil(T / out.edie_dt_s - 1e-9));
    for (std::size_t b = 0; b < bins; ++b)
      lanes_.t_s.push_back(std::min(T, (b + 0.5) * out.edie_dt_s));
    lanes_.vehicles.assign(bins * lanes_.lane_ids.size(), 0.0);
    lanes_.halting.assign(bins * lanes_.lane_ids.size(), 0.0);
    lane_steps_.assign(bins, 0.0);
    vtype_decel_human_ = libsumo::VehicleType::getDecel(kTypeHuman);
    vtype_decel_av_ = libsumo::VehicleType::getDecel(kTypeAv);
    emergency_decel_ = libsumo::VehicleType::getEmergencyDecel(kTypeHuman);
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

double Microsim::Position(const std::string& road, double p) const {
  if (road == kEdgeUp) return p;
  if (road == kEdgeZone) return opts_.zone.start_m + p;
  if (road == kEdgeDown) return opts_.zone.end_m + p;
  return std::numeric_limits<double>::quiet_NaN();
}

void Microsim::SetTargets(TargetProfile p) {
  if (!opts_.av.probe_speeds_mps.empty())
    throw std::logic_error("av.probe_speeds_mps fixes every AV's target: no plan may be sent");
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

void Microsim::ControlOne(const std::string& id, Vehicle& v, bool controlled, double target,
                          int gap) {
  const VehicleControllerOptions& c = opts_.av_controller;
  if (c.mode == AvControlMode::kCap) {
    const double speed = controlled ? target : libsumo::VehicleType::getMaxSpeed(kTypeAv);
    if (!controlled) gap = 0;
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
    return;
  }
  // follower_stopper / gap_opener: a next-speed command every step while controlled.
  const bool opener = c.mode == AvControlMode::kGapOpener;
  if (!controlled) v.gap_opener.initialised = false;
  if (!controlled) {
    if (v.driven) {
      libsumo::Vehicle::setSpeed(id, -1.0);  // back to the vType's car following
      v.driven = false;
      v.command = -1.0;
      ++counts_.control_calls;
    }
    return;
  }
  ControllerInput in;
  in.speed_mps = v.speed;
  in.target_mps = target;
  in.time_gap_s = opts_.av.tau_by_gap_s[static_cast<std::size_t>(gap)];
  in.speed_limit_mps = libsumo::Vehicle::getAllowedSpeed(id);
  const double look = LeaderLookahead(c, opts_.speed_limit_mps, in.time_gap_s);
  const std::pair<std::string, double> leader = libsumo::Vehicle::getLeader(id, look);
  if (!leader.first.empty()) {
    // getLeader measures from the front bumper + minGap to the leader's back.
    in.gap_m = leader.second + opts_.human.min_gap_m;
    in.leader_speed_mps = libsumo::Vehicle::getSpeed(leader.first);
    // Failsafe (header comment): SUMO's car following brakes harder than b here.
    const double v_safe =
        libsumo::Vehicle::getFollowSpeed(id, v.speed, leader.second, in.leader_speed_mps,
                                         libsumo::Vehicle::getDecel(leader.first), leader.first);
    if (v_safe < v.speed - opts_.human.decel_mps2 * dt_ - 1e-9) {
      if (opener) GapOpenerDesiredSpeed(c.gap_opener, in, dt_, &v.gap_opener);  // keep its memory
      if (v.driven) libsumo::Vehicle::setSpeed(id, -1.0);
      v.driven = false;
      v.command = -1.0;
      ++counts_.failsafe_steps;
      ++counts_.control_calls;
      return;
    }
  }
  if (opener) in.target_mps = GapOpenerDesiredSpeed(c.gap_opener, in, dt_, &v.gap_opener);
  const double next =
      NextSpeed(opener ? lower_layer_ : c, in, opts_.human.accel_mps2, opts_.human.decel_mps2, dt_);
  libsumo::Vehicle::setSpeed(id, next);
  v.command = next;
  v.driven = true;
  ++counts_.control_calls;
}

void Microsim::ControlAvs() {
  const bool probe = !opts_.av.probe_speeds_mps.empty();
  const bool every_step = opts_.av_controller.mode != AvControlMode::kCap;
  const bool opener = opts_.av_controller.mode == AvControlMode::kGapOpener;
  if (!probe && !has_targets_ && !control_dirty_) return;
  for (const std::string& id : av_ids_) {
    auto it = vehicles_.find(id);
    if (it == vehicles_.end()) continue;  // left the road
    Vehicle& v = it->second;
    const bool on_corridor = std::isfinite(v.x);
    bool controlled = false;
    double target = 0.0;
    int gap = 0;
    if (probe && on_corridor) {
      const auto& ps = opts_.av.probe_speeds_mps;
      target = ps[static_cast<std::size_t>(v.av_index) % ps.size()];
      controlled = true;
    } else if (has_targets_ && on_corridor) {
      double t = 0.0;
      if (opener) {  // the reference the opener takes from the targets ahead
        const GapOpenerOptions& go = opts_.av_controller.gap_opener;
        ahead_.clear();
        for (double d : go.reference_lookahead_m) ahead_.push_back(targets_.SpeedAt(v.x + d));
        t = GapOpenerReference(go, ahead_);
      } else {
        t = targets_.SpeedAt(v.x);
      }
      target = std::max(opts_.av.min_target_speed_mps, t);
      gap = targets_.GapAt(v.x);
      controlled = true;
    }
    // The authors' zone (zone_law.h): inside it the AVs drive as humans.
    if (controlled && !opts_.zone.avs_controlled && v.x >= opts_.zone.start_m &&
        v.x < opts_.zone.end_m)
      controlled = false;
    // The discharge region (VehicleControllerOptions::release_region_m): as humans there.
    if (controlled && !probe && InReleaseRegion(opts_.av_controller, v.x)) controlled = false;
    // Mandatory lane changes go before the target (header comment).
    const bool release = controlled && WantsStrategicChange(id);
    if (release) {
      controlled = false;
      ++counts_.lane_change_steps;
    }
    if (controlled || release || control_dirty_ || every_step)
      ControlOne(id, v, controlled, target, gap);
  }
  control_dirty_ = false;
}

void Microsim::Step() {
  if (done()) return;
  // 1. Zone law from the vehicles on the zone now (paper: "at each time step").
  const int n = libsumo::Edge::getLastStepVehicleNumber(kEdgeZone);
  const double limit = opts_.zone.SpeedLimit(n);
  if (opts_.zone.PerVehicle())
    EnforceZonePerVehicle(limit);
  else
    libsumo::Edge::setMaxSpeed(kEdgeZone, limit);
  metrics_.AddZoneState(time_s_, opts_.zone.Congested(opts_.zone.Density(n), zone_peak_));
  zone_.t_s.push_back(time_s_);
  zone_.vehicles.push_back(n);
  zone_.speed_limit_mps.push_back(limit);

  // 2. One SUMO step.
  libsumo::Simulation::step();
  ++step_;
  time_s_ = libsumo::Simulation::getTime();
  const double t = time_s_, t_mid = t - 0.5 * dt_;

  // 3. Sample every vehicle.
  const int colliding = libsumo::Simulation::getCollidingVehiclesNumber();
  counts_.collisions += colliding;
  if (colliding > 0)
    for (const libsumo::TraCICollision& c : libsumo::Simulation::getCollisions()) {
      // vType ids of the two (a vehicle-specific copy is "<type>@<id>").
      if (c.colliderType.rfind(kTypeAv, 0) == 0) ++counts_.collisions_av_collider;
      if (c.victimType.rfind(kTypeAv, 0) == 0) ++counts_.collisions_av_victim;
    }
  counts_.emergency_stops += libsumo::Simulation::getEmergencyStoppingVehiclesNumber();
  counts_.sumo_departed += libsumo::Simulation::getDepartedNumber();
  counts_.sumo_arrived += libsumo::Simulation::getArrivedNumber();
  const bool ping = opts_.observation.pings && Crosses(t, dt_, opts_.observation.ping_period_s);
  const bool frame = Crosses(t, dt_, opts_.output.av_sample_s);
  if (frame) av_frame_t_.push_back(t);
  const double z_start = opts_.zone.start_m, z_end = opts_.zone.end_m;
  const double z_mid = 0.5 * (z_start + z_end);
  step_samples_.clear();
  int64_t halted = 0;
  const HumanNoiseOptions& hn = opts_.human_noise;
  const bool accel_noise = hn.model == HumanNoiseModel::kAccel && hn.sigma_error > 0.0;
  const double noise_decay = std::exp(-dt_ / hn.drive_persistence_s);
  const double noise_kick =
      hn.sigma_error * opts_.human.accel_mps2 * std::sqrt(1.0 - noise_decay * noise_decay);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (const std::string& id : libsumo::Vehicle::getIDList()) {
    auto [it, inserted] = vehicles_.try_emplace(id);
    Vehicle& v = it->second;
    const double speed = libsumo::Vehicle::getSpeed(id);
    const std::string road = libsumo::Vehicle::getRoadID(id);
    const double x = Position(road, libsumo::Vehicle::getLanePosition(id));
    const double odo = libsumo::Vehicle::getDistance(id);
    double dist;
    if (inserted) {
      ++counts_.departed;
      v.is_av = libsumo::Vehicle::getTypeID(id) == kTypeAv;
      v.decel_b = v.is_av ? vtype_decel_av_ : vtype_decel_human_;
      if (road == kEdgeOnRamp) ++counts_.on_ramp_departed;
      if (v.is_av) {
        v.av_index = static_cast<int>(av_ids_.size());
        av_ids_.push_back(id);
        ++counts_.avs;
      }
      // Inserted during this step: the odometer starts at 0 at the insertion point.
      dist = std::min(std::max(0.0, odo), speed * dt_);
    } else {
      dist = std::max(0.0, odo - v.odometer);
      // Emergency braking as SUMO defines it (header comment).
      const double decel = (v.speed - speed) / dt_;
      if (decel > v.decel_b + 1e-6) {
        ++(v.is_av ? counts_.emergency_braking_av : counts_.emergency_braking_human);
        if (decel >= emergency_decel_ - 1e-6) ++counts_.emergency_braking_severe;
      }
      double& mx = v.is_av ? counts_.max_decel_av_mps2 : counts_.max_decel_human_mps2;
      mx = std::max(mx, decel);
      // Probes on the mainline only (a ramp position is NaN and never crosses).
      if (v.x < z_start && x >= z_start) metrics_.AddCrossing(Probe::kUpstream, t, dt_);
      if (v.x < z_mid && x >= z_mid) metrics_.AddCrossing(Probe::kMiddle, t, dt_);
      if (v.x < z_end && x >= z_end) metrics_.AddCrossing(Probe::kDownstream, t, dt_);
    }
    if (road == kEdgeOffRamp) v.off_ramp = true;
    const double prev_speed = v.speed;
    v.x = x;
    v.odometer = odo;
    v.speed = speed;
    v.seen = step_;
    if (speed < kHaltingSpeedMps) ++halted;
    if (accel_noise && !v.is_av && speed > 0.0) {
      v.accel_error = v.accel_error * noise_decay + noise_kick * normal(noise_rng_);
      v.speed = std::max(0.0, speed + v.accel_error * dt_);
      libsumo::Vehicle::setPreviousSpeed(id, v.speed);
    }
    // The step's acceleration (0 at a vehicle's first step), for the PFM fuel model.
    const double accel = inserted ? 0.0 : (speed - prev_speed) / dt_;
    metrics_.AddSample(speed, dist, dt_, libsumo::Vehicle::getFuelConsumption(id), accel);
    if (!std::isfinite(x)) continue;  // on a ramp: not part of the corridor's cells
    // Midpoint of the step on the corridor (a vehicle that just left a ramp is binned at x).
    const double x_mid = std::max(0.0, x - 0.5 * std::min(dist, x));
    edie_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    map_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    segments_.Add(t_mid, x_mid, dist, dt_, v.is_av);
    step_samples_.push_back({x_mid, dist, v.is_av ? v.av_index : -1});
    if (v.is_av) {
      if (ping) {
        AvPing& p = pings_.emplace_back(AvPing{id, t, x, speed});
        // The radar: getLeader measures from the front bumper + minGap to the leader's back.
        const std::pair<std::string, double> lead = libsumo::Vehicle::getLeader(id, kRadarRangeM);
        if (!lead.first.empty() && lead.second + opts_.human.min_gap_m <= kRadarRangeM)
          p.gap_m = std::max(0.0, lead.second + opts_.human.min_gap_m);
      }
      if (frame)
        av_samples_.push_back({static_cast<uint32_t>(av_frame_t_.size() - 1),
                               static_cast<uint32_t>(v.av_index), x, speed});
    }
  }
  AddAvFrameSamples(t_mid);
  SampleLanes(t_mid);
  // Vehicles that left the network in this step.
  for (const std::string& id : libsumo::Simulation::getArrivedIDList()) {
    auto it = vehicles_.find(id);
    if (it != vehicles_.end()) {
      if (it->second.off_ramp) ++counts_.off_ramp_arrived;
      vehicles_.erase(it);
    }
    ++counts_.arrived;
  }
  counts_.running_end = libsumo::Vehicle::getIDCount();
  counts_.halted_end = halted;
  // The insertion backlog: its wait every step (metrics.h), its size every interval.
  const int64_t pending = static_cast<int64_t>(libsumo::Simulation::getPendingVehicles().size());
  metrics_.AddInsertionWait(pending, dt_);
  if (Crosses(t, dt_, opts_.observation.interval_s) || done()) {
    counts_.pending_max = std::max(counts_.pending_max, pending);
    counts_.pending_end = pending;
  }
  // 4. AV control for the next step.
  ControlAvs();
}

void Microsim::EnforceZonePerVehicle(double v_bn) {
  // Release the vehicles forced last step that left the zone or fell below V_BN, then
  // force those at or above it (zone_law.h, "idm_equilibrium"). A released vehicle gets
  // back its controller's command, or -1 (its own car following).
  const double decel = opts_.zone.forced_decel_mps2;
  std::vector<std::string> still;
  for (const std::string& id : libsumo::Edge::getLastStepVehicleIDs(kEdgeZone)) {
    auto it = vehicles_.find(id);
    if (it == vehicles_.end()) continue;  // inserted on the zone this step (ramps): next step
    Vehicle& v = it->second;
    if (v.speed >= v_bn) {
      double cmd = std::max(0.0, v.speed - decel * dt_);
      if (v.command >= 0.0) cmd = std::min(cmd, v.command);
      ++counts_.zone_forced_steps;
      // min(IDM, -decel): where the car following behind the leader brakes harder than the
      // forced braking, it governs, and it must keep SUMO's emergency braking (a commanded
      // speed is bounded by the vType's decel: the collisions of a commanded vehicle).
      const std::pair<std::string, double> leader =
          libsumo::Vehicle::getLeader(id, kZoneLeaderLookaheadM);
      if (!leader.first.empty()) {
        const double v_follow = libsumo::Vehicle::getFollowSpeed(
            id, v.speed, leader.second, libsumo::Vehicle::getSpeed(leader.first),
            libsumo::Vehicle::getDecel(leader.first), leader.first);
        if (v_follow < cmd) {
          if (v.zone_forced) libsumo::Vehicle::setSpeed(id, v.command);
          v.zone_forced = false;
          ++counts_.zone_follow_steps;
          continue;
        }
      }
      libsumo::Vehicle::setSpeed(id, cmd);
      v.zone_forced = true;
      still.push_back(id);
    } else if (v.zone_forced) {
      libsumo::Vehicle::setSpeed(id, v.command);
      v.zone_forced = false;
    }
  }
  std::sort(still.begin(), still.end());
  for (const std::string& id : zone_forced_) {
    if (std::binary_search(still.begin(), still.end(), id)) continue;
    auto it = vehicles_.find(id);
    if (it == vehicles_.end() || !it->second.zone_forced) continue;  // gone, or released above
    libsumo::Vehicle::setSpeed(id, it->second.command);
    it->second.zone_forced = false;
  }
  zone_forced_ = std::move(still);
}

void Microsim::SampleLanes(double t_mid) {
  if (lane_steps_.empty()) return;
  const std::size_t nl = lanes_.lane_ids.size();
  const std::size_t b =
      std::min(lane_steps_.size() - 1,
               static_cast<std::size_t>(std::max(0.0, t_mid) / opts_.output.edie_dt_s));
  // Running means: the record is complete at every step (a run cut short keeps its bins).
  const double k = ++lane_steps_[b];
  for (std::size_t l = 0; l < nl; ++l) {
    const std::string& id = lanes_.lane_ids[l];
    double& veh = lanes_.vehicles[b * nl + l];
    double& halt = lanes_.halting[b * nl + l];
    veh += (libsumo::Lane::getLastStepVehicleNumber(id) - veh) / k;
    halt += (libsumo::Lane::getLastStepHaltingNumber(id) - halt) / k;
  }
}

std::vector<StandstillVehicle> Microsim::Standstill(int per_lane) const {
  std::vector<StandstillVehicle> out;
  for (std::size_t l = 0; l < lanes_.lane_ids.size(); ++l) {
    const std::string& lane = lanes_.lane_ids[l];
    const double length = libsumo::Lane::getLength(lane);
    std::vector<std::pair<double, std::string>> halted;
    for (const std::string& id : libsumo::Lane::getLastStepVehicleIDs(lane))
      if (libsumo::Vehicle::getSpeed(id) < kHaltingSpeedMps)
        halted.push_back({libsumo::Vehicle::getLanePosition(id), id});
    std::sort(halted.begin(), halted.end(), std::greater<>());
    for (int r = 0; r < per_lane && r < static_cast<int>(halted.size()); ++r) {
      const std::string& id = halted[static_cast<std::size_t>(r)].second;
      StandstillVehicle s;
      s.t_s = time_s_;
      s.lane = static_cast<int>(l);
      s.rank = r;
      s.id = id;
      s.lane_position_m = halted[static_cast<std::size_t>(r)].first;
      s.to_lane_end_m = length - s.lane_position_m;
      const std::vector<std::string> route = libsumo::Vehicle::getRoute(id);
      s.route = route.front() == kEdgeOnRamp   ? RouteKind::kMerge
                : route.back() == kEdgeOffRamp ? RouteKind::kExit
                                               : RouteKind::kThrough;
      auto it = vehicles_.find(id);
      s.is_av = it != vehicles_.end() && it->second.is_av;
      s.driven = it != vehicles_.end() && it->second.driven;
      s.waiting_s = libsumo::Vehicle::getWaitingTime(id);
      for (const libsumo::TraCIBestLanesData& d : libsumo::Vehicle::getBestLanes(id))
        if (d.laneID == lane) s.best_lane_offset = d.bestLaneOffset;
      s.lc_right = libsumo::Vehicle::getLaneChangeState(id, -1).second;
      s.lc_left = libsumo::Vehicle::getLaneChangeState(id, 1).second;
      const std::pair<std::string, double> lead = libsumo::Vehicle::getLeader(id, 100.0);
      if (!lead.first.empty()) s.leader_gap_m = lead.second;
      out.push_back(std::move(s));
    }
  }
  return out;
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

void Microsim::AddAvFrameSamples(double t_mid) {
  if (av_ids_.empty()) return;
  const OutputOptions& out = opts_.output;
  const double R = out.av_frame_range_m, dxi = out.av_frame_dx_m;
  std::sort(step_samples_.begin(), step_samples_.end(),
            [](const StepSample& a, const StepSample& b) { return a.x_mid < b.x_mid; });
  const uint64_t tbin = static_cast<uint64_t>(std::max(0.0, t_mid) / out.edie_dt_s);
  for (const StepSample& a : step_samples_) {
    if (a.av < 0) continue;
    if (a.x_mid - R < 0.0 || a.x_mid + R > opts_.length_m) continue;  // frame off the corridor
    FrameBin& b = frame_[(static_cast<uint64_t>(a.av) << 32) | tbin];
    if (b.time.empty()) {
      b.dist.assign(frame_nxi_, 0.0);
      b.rel.assign(frame_nxi_, 0.0);
      b.time.assign(frame_nxi_, 0.0);
    }
    b.av_dist += a.dist;
    b.av_time += dt_;
    b.av_x_time += a.x_mid * dt_;
    auto lo = std::lower_bound(step_samples_.begin(), step_samples_.end(), a.x_mid - R,
                               [](const StepSample& s, double x) { return s.x_mid < x; });
    for (auto it = lo; it != step_samples_.end() && it->x_mid < a.x_mid + R; ++it) {
      if (&*it == &a) continue;
      const std::size_t k =
          std::min(frame_nxi_ - 1, static_cast<std::size_t>((it->x_mid - (a.x_mid - R)) / dxi));
      b.dist[k] += it->dist;
      b.rel[k] += it->dist - a.dist;
      b.time[k] += dt_;
    }
  }
}

std::vector<AvFrameCell> Microsim::av_frame_cells() const {
  std::vector<AvFrameCell> cells;
  const OutputOptions& out = opts_.output;
  std::vector<uint64_t> keys;
  keys.reserve(frame_.size());
  for (const auto& kv : frame_) keys.push_back(kv.first);
  std::sort(keys.begin(), keys.end());
  const auto& ps = opts_.av.probe_speeds_mps;
  for (uint64_t key : keys) {
    const FrameBin& b = frame_.at(key);
    if (!(b.av_time > 0.0)) continue;
    const int av = static_cast<int>(key >> 32);
    const double tb = static_cast<double>(key & 0xffffffffu);
    const double w = b.av_dist / b.av_time;
    for (std::size_t k = 0; k < frame_nxi_; ++k) {
      AvFrameCell c;
      c.av = av;
      c.t_s = (tb + 0.5) * out.edie_dt_s;
      c.xi_m = -out.av_frame_range_m + (k + 0.5) * out.av_frame_dx_m;
      c.av_x_m = b.av_x_time / b.av_time;
      c.av_speed_mps = w;
      c.av_time_s = b.av_time;
      const double area = out.av_frame_dx_m * b.av_time;
      c.density_veh_per_m = b.time[k] / area;
      c.flow_veh_per_s = b.dist[k] / area;
      c.relative_flow_veh_per_s = b.rel[k] / area;
      if (!ps.empty()) c.target_mps = ps[static_cast<std::size_t>(av) % ps.size()];
      cells.push_back(c);
    }
  }
  return cells;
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
