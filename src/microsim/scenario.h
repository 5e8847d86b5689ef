// The SUMO scenario of the paper's numerical experiment ("Numerical Experiments",
// "Simulator" and "Test environment"): a single-lane corridor with a 600 m weaving zone
// whose speed limit follows the zone law (zone_law.h), IDM human drivers, a share of AVs
// (a separate vType) and a morning-peak demand. Everything SUMO reads is generated here
// from the options: plain .nod/.edg XML compiled by SUMO's netconvert, and a .rou.xml of
// vTypes and <flow> elements. Nothing is checked in that the config cannot rebuild.
//
// Network: nodes at 0, zone.start_m, zone.end_m, length_m on a straight line; edges
// "up" [0, start], "zone" [start, end], "down" [end, length], corridor.lanes lanes each
// (edge lengths forced, so that the corridor position is edge offset + lane position
// exactly), no internal junction links.
//
// Ramps ([ramps], enabled = true): a weaving area as on I-24 (an on-ramp followed by an
// off-ramp, joined by an auxiliary lane; HCM 7th ed., ch. 13, a "one-sided ramp weave").
// The on-ramp "on" (one lane, ramps.on_length_m) joins the zone edge at zone.start_m, where
// the zone gets an auxiliary lane 0 (the zone has corridor.lanes + 1 lanes) that ends in
// the off-ramp "off" (one lane, ramps.off_length_m) at zone.end_m: on-ramp vehicles must
// change out of lane 0 inside the zone, exiting ones into it (SUMO's LC2013 lane changes).
// Mainline lanes i of "up" continue as lane i + 1 of the zone and lane i of "down". Ramp
// vehicles are part of the metrics (VMT, fuel, speeds) but not of the corridor's Edie cells.
//
// Demand: the piecewise-linear flow q(t) (knots demand.times_s, demand.flow_veh_per_h;
// constant beyond the knots; all lanes) becomes one <flow> per piece of demand.piece_s
// seconds at the exact mean of q over the piece; arrivals are Poisson (SUMO
// period="exp(rate)") or uniform (vehsPerHour). Each vehicle is an AV with probability
// demand.av_share (a vTypeDistribution over the vTypes "human" and "av", drawn with SUMO's
// --seed). With ramps, the mainline flow takes the off-ramp with probability
// ramps.off_share (a routeDistribution) and ramps.on_flow_veh_per_h (knots demand.times_s)
// enters at the on-ramp.
//
// Drivers: IDM (Treiber, Hennecke & Helbing, Phys. Rev. E 62, 2000; parameter values of
// Treiber & Kesting, "Traffic Flow Dynamics", 2013, Table 11.2 / sec. 11.3.6 for highways:
// a = 1.0 m/s^2, b = 1.5 m/s^2, s0 = 2 m, delta = 4, T = 1.0-1.5 s; configs/microsim.toml
// says which T and why). The AV vType is the same IDM with the time headway of ACC gap
// setting 0 (so that with --controller none and human_noise.model = "none" the AVs drive as
// humans do); under control the vehicle controller drives it (vehicle_controller.h).
//
// Human variability ([human_noise]; SUMO 1.15's IDM ignores sigma): "none" (the IDM above),
// "eidm" (SUMO's Extended IDM, Salles, Kaufmann & Reuss, SUMO User Conference 2020: the IDM
// with the Human Driver Model's reaction time and Wiener-process estimation and driving
// errors, Treiber, Kesting & Helbing, Physica A 360, 2006) or "krauss" (SUMO's Krauss model
// with dawdling sigma, Krauss 1998) or "accel" (the IDM above plus EIDM's driving error: an
// Ornstein-Uhlenbeck acceleration error of std sigma_error x accel_mps2 and correlation
// time drive_persistence_s, Salles et al. 2020 after the HDM, added to each human's speed
// after every step through libsumo, Vehicle::setPreviousSpeed; microsim.h). action_step_s
// adds SUMO's actionStepLength (a reaction time) to any of them. Only the humans get it:
// the AVs' stock ACC is a machine and stays the noise-free IDM, under every controller.
#ifndef VSL_SRC_MICROSIM_SCENARIO_H_
#define VSL_SRC_MICROSIM_SCENARIO_H_

#include <array>
#include <string>
#include <vector>

#include "src/io/config.h"
#include "src/microsim/energy_model.h"
#include "src/microsim/vehicle_controller.h"
#include "src/microsim/zone_law.h"

namespace vsl::microsim {

struct IdmDriver {
  double accel_mps2 = 1.0;    // a, maximum acceleration
  double decel_mps2 = 1.5;    // b, comfortable deceleration
  double tau_s = 1.2;         // T, desired time headway
  double min_gap_m = 2.0;     // s0, jam distance
  double length_m = 5.0;      // vehicle length
  double delta = 4.0;         // acceleration exponent
  double speed_factor = 1.0;  // SUMO: desired speed = speed_factor * speed limit
  double speed_dev = 0.0;     // SUMO: std of the per-driver speed factor (0 = homogeneous)
  std::string emission_class = "HBEFA3/PC_G_EU4";  // SUMO emission (and fuel) model
  void Validate(const std::string& prefix) const;
};

struct DemandOptions {
  std::vector<double> times_s = {0.0, 900.0, 1800.0, 2400.0, 4200.0, 5400.0};
  std::vector<double> flow_veh_per_h = {1116.0, 1602.0, 1602.0, 1368.0, 1368.0, 1116.0};
  double piece_s = 60.0;  // one <flow> element per piece
  double av_share = 0.04;
  bool poisson = true;  // "poisson" | "uniform" in the config
  // mode "platoon" (the authors' closed platoon, issue 25): instead of the flows above,
  // platoon_vehicles vehicles that reach the corridor start undisturbed at
  // platoon_speed_mps with the spacing platoon_time_gap_s x v + the vehicle length (the
  // authors' 1.1 v + l), i.e. vehicle i departs at x = 0 at t_i = i (T_gap v + l) / v at
  // speed v; a vehicle that cannot be inserted then waits in SUMO's insertion queue.
  bool platoon = false;  // "flow" | "platoon" in the config (key mode)
  int platoon_vehicles = 1400;
  double platoon_speed_mps = 20.0;
  double platoon_time_gap_s = 1.1;
  void Validate(const std::string& prefix = "demand") const;
  // The platoon's arrival rate at the corridor start at t (veh/s): v / (T_gap v + l) while
  // it lasts (platoon_vehicles headways), 0 after.
  double PlatoonRate(double t_s, double vehicle_length_m) const;
  // q(t) (veh/h), linear between knots, constant outside.
  double FlowAt(double t_s) const;
  // (1 / (b - a)) int_a^b q(t) dt, exact for the piecewise-linear q.
  double MeanFlow(double a_s, double b_s) const;
};

// The simulated measurements the planner is given (paper, "TSE Enhancement").
struct ObservationOptions {
  double interval_s = 60.0;         // control interval: one TSE snapshot and plan each
  double latency_s = 180.0;         // INRIX latency (paper: 3 minutes), multiple of interval
  double segment_length_m = 400.0;  // INRIX-like segment length of the mean speeds
  double ping_period_s = 2.0;       // AV ping period (paper: 30 pings per 60 s interval)
  bool pings = true;                // false: no pings, the planner sees the segments only
  void Validate(const std::string& prefix = "observation") const;
};

// Human variability (header comment). EIDM keys are SUMO's EIDM attributes; the others
// (jerk bounds, drive-off, coolness) keep SUMO's defaults.
enum class HumanNoiseModel { kNone, kEidm, kKrauss, kAccel };
struct HumanNoiseOptions {
  HumanNoiseModel model = HumanNoiseModel::kNone;
  double reaction_time_s = 0.5;          // EIDM treaction
  double sigma_gap = 0.1;                // EIDM sigmagap: relative gap estimation error
  double sigma_leader = 0.02;            // EIDM sigmaleader: leader speed estimation error
  double sigma_error = 0.1;              // EIDM sigmaerror: driving (acceleration) error
  double estimate_persistence_s = 10.0;  // EIDM tPersEstimate: correlation time of estimates
  double drive_persistence_s = 3.0;      // EIDM tPersDrive: correlation time of driving error
  double coolness = 0.99;                // EIDM ccoolness: weight of the ACC model's CAH
  double sigma = 0.5;                    // Krauss dawdling
  // SUMO actionStepLength of the humans (0: every step): they decide only every
  // action_step_s, a reaction time (SUMO Car-Following-Models; any model, "none" included).
  double action_step_s = 0.0;
  void Validate(const std::string& prefix = "human_noise") const;
};

struct AvControlOptions {
  // ACC gap setting max_headway 0/1/2 of the plan -> the AV's time headway T (s): its IDM
  // T under "cap", the FollowerStopper's time gap under "follower_stopper".
  std::array<double, 3> tau_by_gap_s = {1.2, 1.6, 2.0};
  double min_target_speed_mps = 1.0;  // targets are floored here (an AV never stops on purpose)
  // Non-empty: probe runs (alpha and the one-lane AV law, calibration.h). AV number k (in
  // insertion order) gets the constant target probe_speeds_mps[k % size] from its insertion
  // on, through the controller; no planner may run.
  std::vector<double> probe_speeds_mps;
  void Validate(const std::string& prefix = "av") const;
};

// The on-ramp / off-ramp weave (header comment).
struct RampOptions {
  bool enabled = false;
  double on_length_m = 400.0;                       // on-ramp, ends at zone.start_m
  double off_length_m = 400.0;                      // off-ramp, starts at zone.end_m
  std::vector<double> on_flow_veh_per_h = {600.0};  // knots demand.times_s (or one value)
  double off_share = 0.1;  // share of the mainline demand that leaves at the off-ramp
  void Validate(const std::string& prefix = "ramps") const;
  // On-ramp demand at t (veh/h): linear between the knots of `times_s`, constant outside.
  double OnFlowAt(const std::vector<double>& times_s, double t_s) const;
};

struct OutputOptions {
  double edie_dx_m = 100.0;  // Edie cells of the density-throughput scatter (paper: 100 m)
  double edie_dt_s = 60.0;   // ... and 60 s
  double map_dx_m = 50.0;    // time-space speed map of the figure
  double map_dt_s = 10.0;
  double av_sample_s = 5.0;  // AV trajectory samples (figure overlay, HDF5)
  bool figures = true;       // PNGs next to --out
  // The window of the "congested" throughput (metrics.h): the same for every controller;
  // clipped to the run.
  std::array<double, 2> congested_window_s = {1200.0, 5400.0};
  // Edie cells in each AV's frame (microsim.h, AvFrameCell): xi = x - x_AV in
  // [-av_frame_range_m, av_frame_range_m) by av_frame_dx_m, time by edie_dt_s.
  double av_frame_dx_m = 100.0;
  double av_frame_range_m = 500.0;
  // The fuel model of fuel_gal and MPG (energy_model.h): SUMO's HBEFA3 or the paper's
  // PFM2019RAV4.
  EnergyModel energy_model = EnergyModel::kHbefa3;
  // vsl microsim prints the paper's table (its six rows, ours beside the paper's values).
  bool paper_table = false;
  void Validate(const std::string& prefix = "output") const;
};

struct MicrosimOptions {
  double length_m = 11000.0;              // corridor length
  double speed_limit_mps = 30.0;          // corridor speed limit (and zone limit at low density)
  int lanes = 1;                          // mainline lanes (the zone has one more with ramps)
  double step_length_s = 0.5;             // SUMO step
  bool ballistic = true;                  // SUMO --step-method.ballistic (better with IDM at 0.5 s)
  double duration_s = 5400.0;             // simulated time
  std::string netconvert = "netconvert";  // SUMO's network compiler (PATH lookup)
  ZoneLaw zone;
  DemandOptions demand;
  IdmDriver human;
  HumanNoiseOptions human_noise;
  AvControlOptions av;
  VehicleControllerOptions av_controller;
  RampOptions ramps;
  ObservationOptions observation;
  OutputOptions output;
  // Checks every part and the cross-key rules; vsl::InputError naming the key.
  void Validate() const;
};

// Reads the tables [corridor], [sim], [zone], [demand], [human], [human_noise], [av],
// [av_controller], [ramps], [observation], [output] (missing keys keep the defaults above),
// validates, and returns the options. A bad value is a vsl::InputError naming the file,
// line and key ("<file>:<line>: key '<table.key>': ..."). Keys outside these tables are the
// caller's (Config::CheckAllKeysUsed).
MicrosimOptions ParseMicrosimOptions(const io::Config& config);

// The humans' IDM equilibrium (idm_equilibrium.h): v0 = human.speed_factor x the corridor
// speed limit (SUMO's desired speed), T, s0, l and delta of [human]. ParseMicrosimOptions
// and Microsim put it into zone.idm (the IDM-equilibrium zone law reads it).
IdmEquilibrium HumanEquilibrium(const MicrosimOptions& o);

// The generated SUMO inputs.
struct ScenarioFiles {
  std::string net_xml;     // netconvert output
  std::string routes_xml;  // vTypes + flows
};
// The .nod.xml / .edg.xml / .con.xml / .rou.xml texts (tests read them).
std::string NodesXml(const MicrosimOptions& o);
std::string EdgesXml(const MicrosimOptions& o);
std::string ConnectionsXml(const MicrosimOptions& o);
std::string RoutesXml(const MicrosimOptions& o);
// Writes the XML into dir (existing, writable) and runs netconvert; std::runtime_error with
// netconvert's log when it fails.
ScenarioFiles WriteScenarioFiles(const MicrosimOptions& o, const std::string& dir);

// Edge ids and their offsets along the corridor.
inline constexpr const char* kEdgeUp = "up";
inline constexpr const char* kEdgeZone = "zone";
inline constexpr const char* kEdgeDown = "down";
inline constexpr const char* kEdgeOnRamp = "on";
inline constexpr const char* kEdgeOffRamp = "off";
inline constexpr const char* kTypeHuman = "human";
inline constexpr const char* kTypeAv = "av";

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_SCENARIO_H_
