// One SUMO run of the scenario (scenario.h) through libsumo, SUMO's C++ library: the zone
// law is applied before every step, every vehicle is sampled after it (metrics, Edie
// cells, the planner's simulated measurements), and the AVs are driven towards the
// target speed at their position.
//
// AV control (paper, "Vehicle Controllers": the AV receives the target speed and the ACC
// gap setting and keeps its own safe car following; vehicle_controller.h). With targets
// set, after every step each AV on the corridor gets
//   target  U = max(target(x), av.min_target_speed_mps), gap setting g = max_headway(x),
// where target(x) is linear between the plan's grid points (constant beyond) and
// max_headway(x) is the setting of the grid point at or upstream of x, and then, by
// av_controller.mode:
//   "cap"               U as its maximum speed (Vehicle::setMaxSpeed; SUMO's IDM then uses
//                       min(U, speed limit) as its desired speed) and T = av.tau_by_gap_s[g]
//                       as its IDM time headway (Vehicle::setTau);
//   "follower_stopper"  the next speed of the FollowerStopper (vehicle_controller.h) from
//                       its own speed, its leader (Vehicle::getLeader within
//                       LeaderLookahead) and U, with time gap av.tau_by_gap_s[g], sent by
//                       Vehicle::setSpeed. The speed mode stays SUMO's default 31: the IDM's
//                       safe speed (with the vType's T = tau_by_gap_s[0]) and the vType's
//                       acceleration and deceleration bounds still apply, so the command is
//                       an upper bound. Control released: setSpeed(-1).
//                       Failsafe: speed mode 31 also bounds a commanded speed's deceleration
//                       by the vType's decel b, so a commanded AV cannot brake harder than b
//                       even where SUMO's own car following would. When the IDM's safe speed
//                       behind the leader (Vehicle::getFollowSpeed) is below v - b dt, the AV
//                       is handed back to SUMO's car following for that step (setSpeed(-1):
//                       its IDM with SUMO's emergency braking), counted in failsafe_steps.
//                       (Without it, seeds 1-5 of the default scenario gave 2-8 colliding
//                       vehicles in 3 of 10 FollowerStopper runs.)
//   "gap_opener"        as "follower_stopper" with the gap opener's desired speed
//                       (vehicle_controller.h, from the plan's target averaged at
//                       x + reference_lookahead_m) as its target, same failsafe; the opener's
//                       memory restarts whenever the AV is released.
// The IDM's interaction term and SUMO's safe-speed check stay in force in both modes; the
// deceleration is bounded by the vType's decel (b), so a lower target is approached at most
// at b. Without targets (or with --controller none) the AVs drive as their vType.
// AVs on a ramp are not controlled. Probe runs (av.probe_speeds_mps) fix each AV's target.
//
// Mandatory lane changes (issue 16): an AV whose lane does not continue its route (an exit
// in a through lane, an on-ramp vehicle in the auxiliary lane) is not controlled while
// SUMO's lane-change model wants that change (LC2013's strategic state, right or left; see
// WantsStrategicChange in microsim.cc): it is released as above (setSpeed(-1), or its vType's
// maximum speed and T under "cap") and drives by its vType until it is in a lane of its
// route, then takes the target again (counted in RunCounts::lane_change_steps). Why: a
// commanded speed (Vehicle::setSpeed) replaces the speed SUMO's vehicle would have chosen,
// LC2013's own adaptation included (it slows down or speeds up to fit into a gap, MSCFModel::
// finalizeSpeed -> MSAbstractLaneChangeModel::patchSpeed, which TraCI's
// MSVehicle::processTraCISpeedControl then overrides), so a commanded exiter drove to the end
// of its lane at the target speed. On configs/microsim_4lane.toml, constant:0.26, seed 1, an
// exiting AV stopped at the very end of the zone's lane 1 beside an on-ramp vehicle stopped
// at the end of the auxiliary lane, each wanting the other's lane: a standoff SUMO cannot
// resolve without teleports, and the weave stood still from minute 9 to the end. A real
// ACC is longitudinal: the driver (or the lane-change function) makes a mandatory change
// (paper: "tracking is not enforced"). One lane, or lanes that all continue the route, never
// see this state, so runs without ramps are unchanged.
//
// Human noise "accel" (scenario.h): after every step each human h with speed v > 0 gets
//   e_h <- e_h exp(-dt / tau) + sigma sqrt(1 - exp(-2 dt / tau)) N(0, 1)   (exact OU step)
//   v   <- max(0, v + e_h dt)                         (libsumo Vehicle::setPreviousSpeed)
// with sigma = sigma_error x accel_mps2, tau = drive_persistence_s; the normal draws come
// from a generator seeded with the run's seed, in SUMO's vehicle order (deterministic).
//
// Safety counts (RunCounts): SUMO's collisions (Simulation::getCollidingVehiclesNumber,
// --collision.action warn so that nobody is removed, SUMO's default collision.mingap-factor)
// and emergency braking as SUMO defines it (MSVehicle: a step's deceleration above the
// vType's decel, severity (decel - decel) / (emergencyDecel - decel)), from the speeds of
// consecutive steps, split into AVs and humans, and the severe ones (severity >= 1, the
// level at which SUMO 1.15 prints its "performs emergency braking" warning by default).
//
// libsumo runs one simulation per process: constructing a second Microsim while one is
// alive throws std::logic_error. Runs in sequence are fine (the destructor closes SUMO).
#ifndef VSL_SRC_MICROSIM_MICROSIM_H_
#define VSL_SRC_MICROSIM_MICROSIM_H_

#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <unordered_map>
#include <vector>

#include "src/microsim/edie.h"
#include "src/microsim/metrics.h"
#include "src/microsim/scenario.h"

namespace vsl::microsim {

// A target-speed plan on a grid (the planner's lane plan, converted by the caller).
struct TargetProfile {
  std::vector<double> x_m;        // strictly increasing
  std::vector<double> speed_mps;  // target at x_m
  std::vector<int> max_headway;   // ACC gap setting 0/1/2 at x_m
  // Linear between grid points, constant outside. Requires a non-empty profile.
  double SpeedAt(double x) const;
  // Setting of the last grid point <= x (the first one upstream of the grid).
  int GapAt(double x) const;
  // std::invalid_argument when sizes differ, the grid is not increasing, a speed is not
  // finite and >= 0 or a gap is not 0/1/2.
  void Validate() const;
};

// One AV observation (the fusion module's "ping").
struct AvPing {
  std::string vehicle_id;
  double time_s = 0.0;
  double position_m = 0.0;
  double speed_mps = 0.0;
  // The AV radar's space gap to its leader (m, bumper to bumper, libsumo getLeader within
  // kRadarRangeM; issue 27's density channel); NaN: no leader in range.
  double gap_m = std::numeric_limits<double>::quiet_NaN();
};
inline constexpr double kRadarRangeM = 250.0;  // an ACC radar's range (~150-250 m)

// The zone law over time: one sample per step, before the step.
struct ZoneSeries {
  std::vector<double> t_s, vehicles, speed_limit_mps;
};

// AV trajectories sampled every output.av_sample_s: positions and speeds per frame and
// AV (row-major frames x avs), NaN while an AV is not on the road.
struct AvTracks {
  std::vector<double> t_s;
  std::size_t avs = 0;
  std::vector<double> position_m, speed_mps;
};

// Lane by lane (issue 16: the four-lane weave, whose record otherwise has no lanes): every
// lane of every edge, in the order up_0.., zone_0.. (zone_0 is the auxiliary lane when
// ramps are enabled), down_0.., on_0, off_0 (SUMO lane ids), the mean over the steps of each
// output.edie_dt_s bin of the number of vehicles on the lane and of those halting (SUMO's
// Lane::getLastStepHaltingNumber: speed below 0.1 m/s).
struct LaneSeries {
  std::vector<std::string> lane_ids;
  std::vector<double> t_s;       // bin centres
  std::vector<double> vehicles;  // (bins, lanes) row-major
  std::vector<double> halting;   // (bins, lanes) row-major
};

// One halting vehicle at the head of a standing queue (Microsim::Standstill): what blocks
// a lane. Lane-change states are SUMO's LCA_* bit sets (MSAbstractLaneChangeModel.h /
// SUMOXMLDefinitions.h) as Vehicle::getLaneChangeState returns them (the state after TraCI
// influence) for a change to the right (-1) and to the left (+1): e.g. LCA_STRATEGIC (8)
// | LCA_RIGHT (4) = "must change right for its route"; LCA_BLOCKED_BY_RIGHT_LEADER (2048) /
// _FOLLOWER (4096) say who is in the way.
enum class RouteKind { kThrough = 0, kExit = 1, kMerge = 2 };
struct StandstillVehicle {
  double t_s = 0.0;
  int lane = 0;  // index into LaneSeries::lane_ids
  int rank = 0;  // 0 = the halting vehicle furthest downstream on its lane
  std::string id;
  double lane_position_m = 0.0;
  double to_lane_end_m = 0.0;  // lane length - position of the front bumper
  RouteKind route = RouteKind::kThrough;
  bool is_av = false;
  bool driven = false;            // its speed is commanded (follower_stopper) this step
  double waiting_s = 0.0;         // Vehicle::getWaitingTime: time halted since it last moved
  int best_lane_offset = 0;       // lanes to change (negative: right) to continue the route
  int lc_right = 0, lc_left = 0;  // LCA_* states (above)
  double leader_gap_m = -1.0;     // gap to its leader on the lane (-1: none within 100 m)
};

// Counts of the run besides the metrics.
struct RunCounts {
  int64_t departed = 0;                // vehicles inserted (ramps included)
  int64_t arrived = 0;                 // vehicles that left (downstream end or off-ramp)
  int64_t pending_end = 0;             // demand still waiting for insertion at the end (SUMO queue)
  int64_t pending_max = 0;             // largest insertion backlog seen (sampled every interval)
  int64_t avs = 0;                     // AVs inserted
  int64_t control_calls = 0;           // libsumo setMaxSpeed / setTau / setSpeed calls for the AVs
  int64_t on_ramp_departed = 0;        // inserted on the on-ramp
  int64_t off_ramp_arrived = 0;        // left through the off-ramp
  int64_t sumo_departed = 0;           // SUMO's own count (Simulation::getDepartedNumber, summed)
  int64_t sumo_arrived = 0;            // ... getArrivedNumber
  int64_t running_end = 0;             // vehicles on the road at the end (Vehicle::getIDCount)
  int64_t collisions = 0;              // colliding vehicles, summed over steps
  int64_t collisions_av_collider = 0;  // collisions (Simulation::getCollisions) an AV drove into
  int64_t collisions_av_victim = 0;    // ... an AV was hit from behind
  int64_t failsafe_steps = 0;          // follower_stopper: AV-steps handed to SUMO's car following
  int64_t lane_change_steps = 0;       // AV-steps released for a mandatory lane change (header)
  int64_t zone_forced_steps = 0;       // vehicle-steps at or above V_BN in the IDM-equilibrium zone
  int64_t zone_follow_steps = 0;       // ... of those, braking harder behind the leader (its IDM)
  int64_t halted_end = 0;              // vehicles standing (speed < 0.1 m/s) at the end of the run
  int64_t emergency_stops = 0;         // Simulation::getEmergencyStoppingVehiclesNumber, summed
  int64_t emergency_braking_av = 0;    // AV-steps braking harder than the vType's decel
  int64_t emergency_braking_human = 0;   // ... humans
  int64_t emergency_braking_severe = 0;  // vehicle-steps at severity >= 1 (emergencyDecel)
  double max_decel_av_mps2 = 0.0;        // hardest step deceleration of an AV
  double max_decel_human_mps2 = 0.0;     // ... of a human
};

// One Edie cell in an AV's frame (Edie's definitions on the region
// {t in the time bin, x - x_AV(t) in [xi0, xi0 + dxi)}, all mainline lanes): area
// dxi x (the AV's time in the bin), so that
//   density        = (time spent by the others in the region) / area        (veh/m)
//   flow           = (distance they drove) / area                          (veh/s)
//   relative_flow  = (distance they drove relative to the AV) / area = flow - w density,
// the flow past the AV (Wardrop & Charlesworth's moving observer), w = av_speed_mps the
// AV's mean speed in the bin. Only steps at which the whole frame [x_AV - range, x_AV +
// range) lies on the corridor count.
struct AvFrameCell {
  int av = 0;           // AV index (insertion order)
  double t_s = 0.0;     // bin centre
  double xi_m = 0.0;    // cell centre in the frame (negative: behind the AV)
  double av_x_m = 0.0;  // the AV's mean position in the bin
  double av_speed_mps = 0.0;
  double av_time_s = 0.0;  // the AV's time in the bin (the cell's duration)
  double density_veh_per_m = 0.0, flow_veh_per_s = 0.0, relative_flow_veh_per_s = 0.0;
  double target_mps = -1.0;  // the AV's probe target (probe runs), else -1
};

class Microsim {
 public:
  // Writes the scenario into work_dir (an existing writable directory), runs netconvert and
  // starts SUMO with seed. std::runtime_error (or libsumo's TraCIException) on failure.
  Microsim(const MicrosimOptions& opts, int64_t seed, const std::string& work_dir);
  ~Microsim();
  Microsim(const Microsim&) = delete;
  Microsim& operator=(const Microsim&) = delete;

  double time_s() const { return time_s_; }
  bool done() const { return time_s_ >= opts_.duration_s - 1e-9; }
  // Zone law, one SUMO step, sampling, AV control for the next step.
  void Step();

  // Targets the AVs follow from the next step on (Validate()d); Clear: back to humans
  // (their vType's desired speed and time headway).
  void SetTargets(TargetProfile p);
  void ClearTargets();

  // INRIX-like snapshot: space-mean speed (Edie, distance / time) of each segment of
  // observation.segment_length_m over the interval (t_end - interval_s, t_end]; segments
  // without vehicles report the corridor speed limit (free flow). t_end must be a positive
  // multiple of interval_s, at most time_s().
  void SegmentSpeeds(double t_end, std::vector<double>* centres_m,
                     std::vector<double>* speeds_mps) const;
  // Pings of the AVs with time in (t0, t1], every observation.ping_period_s (none when
  // observation.pings is false).
  std::vector<AvPing> Pings(double t0, double t1) const;

  RunMetrics Metrics() const { return metrics_.Finish(time_s_ > 0.0 ? time_s_ : 1.0); }
  const RunCounts& counts() const { return counts_; }
  const EdieGrid& edie() const { return edie_; }      // output.edie_dx_m x edie_dt_s cells
  const EdieGrid& speed_map() const { return map_; }  // output.map_dx_m x map_dt_s cells
  const ZoneSeries& zone_series() const { return zone_; }
  AvTracks av_tracks() const;
  // The AV-frame cells with time spent in them (AvFrameCell), ordered by (av, t, xi).
  std::vector<AvFrameCell> av_frame_cells() const;
  const MicrosimOptions& options() const { return opts_; }
  const LaneSeries& lane_series() const { return lanes_; }
  // The `per_lane` halting vehicles furthest downstream on every lane now (live libsumo
  // queries, LaneSeries' lane order), for the record's end-of-run snapshot.
  std::vector<StandstillVehicle> Standstill(int per_lane) const;

 private:
  struct Vehicle {
    double x = 0.0;         // corridor position after the last step (NaN on a ramp)
    double odometer = 0.0;  // Vehicle::getDistance after the last step
    double speed = 0.0;     // speed after the last step
    double decel_b = 1.5;   // vType decel (emergency braking above it)
    bool is_av = false;
    bool off_ramp = false;  // seen on the off-ramp
    int av_index = -1;
    double set_speed = -1.0;  // last values sent (AVs), to skip redundant calls
    int set_gap = -1;
    bool driven = false;        // setSpeed in force (follower_stopper)
    double accel_error = 0.0;   // human_noise "accel": the driving error's OU state (m/s^2)
    double command = -1.0;      // the controller's last setSpeed (-1: none in force)
    bool zone_forced = false;   // the IDM-equilibrium zone's forced braking is in force
    GapOpenerState gap_opener;  // av_controller.mode "gap_opener": its memory (reset on release)
    uint64_t seen = 0;
  };
  // Corridor position of a vehicle on road `road` at lane position `pos` (NaN on a ramp).
  double Position(const std::string& road, double pos) const;
  void ControlAvs();
  void ControlOne(const std::string& id, Vehicle& v, bool controlled, double target, int gap);
  void AddAvFrameSamples(double t_mid);
  // The IDM-equilibrium zone law, vehicle by vehicle (zone_law.h), at V_BN = v_bn.
  void EnforceZonePerVehicle(double v_bn);
  void SampleLanes(double t_mid);

  MicrosimOptions opts_;
  double dt_ = 0.5;
  double time_s_ = 0.0;
  uint64_t step_ = 0;
  std::unordered_map<std::string, Vehicle> vehicles_;
  std::vector<std::string> av_ids_;  // by av_index
  MetricsAccumulator metrics_;
  RunCounts counts_;
  EdieGrid edie_, map_, segments_;
  ZoneSeries zone_;
  LaneSeries lanes_;
  std::vector<double> lane_steps_;  // steps summed in each LaneSeries bin
  std::vector<AvPing> pings_;
  // AV samples: (frame, av_index, x, v).
  struct AvSample {
    uint32_t frame;
    uint32_t av;
    double x, v;
  };
  std::vector<AvSample> av_samples_;
  std::vector<double> av_frame_t_;
  ZoneFluxPeak zone_peak_;                // opts_.zone.FluxPeak(), once
  std::vector<std::string> zone_forced_;  // vehicles forced last step (sorted)
  TargetProfile targets_;
  bool has_targets_ = false;
  bool control_dirty_ = false;  // targets changed or cleared: resend to every AV
  // Mainline samples of the step (AV frame): midpoint, distance, vehicle, AV index (or -1).
  struct StepSample {
    double x_mid, dist;
    int av;
  };
  std::vector<StepSample> step_samples_;
  struct FrameBin {
    double av_dist = 0.0, av_time = 0.0, av_x_time = 0.0;
    std::vector<double> dist, rel, time;  // per xi cell: distance, relative distance, time
  };
  std::unordered_map<uint64_t, FrameBin> frame_;  // key av * 2^32 + time bin
  std::size_t frame_nxi_ = 0;
  VehicleControllerOptions lower_layer_;  // the FollowerStopper the gap opener drives with
  std::vector<double> ahead_;             // the gap opener's targets ahead (scratch)
  double vtype_decel_human_ = 1.5, vtype_decel_av_ = 1.5, emergency_decel_ = 9.0;
  std::mt19937_64 noise_rng_;  // human_noise "accel", seeded with the run's seed
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_MICROSIM_H_
