// The paper's evaluation metrics ("Numerical Experiments", "Evaluation metrics"), in its
// units (veh/h, miles, US gallons, mph), accumulated from per-vehicle, per-step samples:
//
//   throughput   vehicles crossing the downstream end of the weaving zone per hour of
//                simulated time (the "bottleneck throughput"), on the mainline (not into
//                the off-ramp); beside it the same count at the zone's upstream end
//                (mainline vehicles entering the zone, not the on-ramp's) and its middle
//                (everyone), and at the downstream end over the congested window only
//                (output.congested_window_s, the same window for every controller);
//   VMT          sum of the distance every vehicle drove on the corridor (vehicles still
//                waiting for insertion drive nothing);
//   fuel         sum over vehicle-steps of SUMO's fuel rate (libsumo
//                Vehicle::getFuelConsumption, mg/s in SUMO >= 1.14, emission model of the
//                vType, default HBEFA3/PC_G_EU4) times the step, converted to volume with
//                SUMO's own gasoline density 742 g/l (HelpersHBEFA3, the density its
//                --emissions.volumetric-fuel option uses) and 3.785411784 l per US gallon;
//   MPG          VMT / fuel (system miles per gallon);
//   mean speed   VMT / VHT: the space-mean speed of the whole run (total distance over
//                total vehicle time);
//   speed std    standard deviation of the instantaneous speed over all vehicle-steps
//                (every step has the same length, so this is the time-weighted std);
//   crossing-interval throughput (the paper's authors' definition, CLEAR
//                trajectory/visualize/time_space_diagram.py, compute_metrics): at each of
//                the three lines, the vehicles that crossed it divided by the time from the
//                first moment one of them was downstream of it to the last moment one of
//                them was upstream (sample times: the step after and before its crossing);
//                0 with fewer than two crossings. For a platoon that passes a line this is
//                its discharge rate, whatever the run's length;
//   fuel (PFM)   with output.energy_model = "pfm2019rav4" (energy_model.h) the fuel is the
//                sum over vehicle-steps of that model's rate at the step's end speed and
//                acceleration, in US gallons (the paper's MPG model);
//   insertion wait
//                the vehicle-hours that demand spent waiting to enter (SUMO's insertion
//                backlog, Simulation::getPendingVehicles, summed over the steps times the
//                step), and the total time = VHT + that wait: a controller that keeps
//                traffic out does not look faster for it (issue 26);
//   zone congested share
//                the share of the congested window's steps in which the zone's law held
//                the zone at its congested speed limit (zone_law.h: at or above full
//                density). Not a paper metric: it tells a zone that a controller kept free
//                from one that is only fed less (issue 16, one lane).
#ifndef VSL_SRC_MICROSIM_METRICS_H_
#define VSL_SRC_MICROSIM_METRICS_H_

#include <array>
#include <cstdint>
#include <limits>
#include <string>

#include "src/microsim/energy_model.h"

namespace vsl::microsim {

inline constexpr double kMetersPerMile = 1609.344;
inline constexpr double kMpsPerMph = 0.44704;
inline constexpr double kGasolineGramsPerLiter = 742.0;  // SUMO HelpersHBEFA3
inline constexpr double kLitersPerUsGallon = 3.785411784;

// Where a vehicle is counted (MetricsAccumulator::AddCrossing).
enum class Probe { kUpstream = 0, kMiddle = 1, kDownstream = 2 };

struct RunMetrics {
  double throughput_veh_per_h = 0.0;  // downstream end of the zone, whole run
  double throughput_up_veh_per_h = 0.0;
  double throughput_mid_veh_per_h = 0.0;
  double throughput_congested_veh_per_h = 0.0;  // downstream end, congested window
  double mpg = 0.0;
  double fuel_gal = 0.0;
  double vmt_mi = 0.0;
  double mean_speed_mph = 0.0;
  double speed_std_mph = 0.0;
  double zone_congested_share = 0.0;  // in [0, 1]; 0 when the window holds no step
  // Crossing-interval throughput (header comment) at the zone's end, start and middle.
  double throughput_interval_veh_per_h = 0.0;
  double throughput_up_interval_veh_per_h = 0.0;
  double throughput_mid_interval_veh_per_h = 0.0;
  EnergyModel energy_model = EnergyModel::kHbefa3;  // the model of fuel_gal and mpg
  double insertion_wait_veh_h = 0.0;                // demand waiting to enter (header comment)
  double total_time_veh_h = 0.0;                    // vht_h + insertion_wait_veh_h
  // Bookkeeping behind the rows.
  int64_t crossings = 0;  // vehicles past the zone end
  int64_t crossings_up = 0, crossings_mid = 0, crossings_congested = 0;
  int64_t zone_window_steps = 0, zone_congested_steps = 0;  // behind zone_congested_share
  double congested_start_s = 0.0, congested_end_s = 0.0;    // the window (end clipped to the run)
  int64_t vehicle_steps = 0;                                // samples
  double vht_h = 0.0;                                       // vehicle hours
  double duration_s = 0.0;  // simulated time the throughput is taken over
};

// The machine-readable line of one run:
// "controller=<c> throughput_veh_per_h=<x> mpg=<m> fuel_gal=<f> vmt_mi=<v>
//  mean_speed_mph=<s> speed_std_mph=<d> throughput_up_veh_per_h=<u>
//  throughput_mid_veh_per_h=<m> throughput_congested_veh_per_h=<c>
//  zone_congested_share=<z> throughput_interval_veh_per_h=<i>
//  throughput_up_interval_veh_per_h=<u> throughput_mid_interval_veh_per_h=<m>
//  energy_model=<hbefa3|pfm2019rav4> insertion_wait_veh_h=<w> total_time_veh_h=<t>"
//  (one line; the first seven keys as before, the
// others appended in the order they were added).
std::string FormatMetricsLine(const std::string& controller, const RunMetrics& m);

class MetricsAccumulator {
 public:
  // One vehicle over one step: its speed at the end of the step (m/s), the distance it
  // covered (m), the step (s), SUMO's fuel rate (mg/s; the "hbefa3" model) and the step's
  // acceleration (m/s^2; the "pfm2019rav4" model).
  void AddSample(double speed_mps, double distance_m, double dt_s, double fuel_mg_per_s,
                 double accel_mps2 = 0.0);
  // A vehicle passed `probe` in the step that ended at t_s (it was upstream at t_s - dt_s).
  void AddCrossing(Probe probe, double t_s, double dt_s);
  void SetEnergyModel(EnergyModel m) { energy_model_ = m; }
  // `pending` vehicles waited to enter during a step of dt_s (SUMO's insertion backlog).
  void AddInsertionWait(int64_t pending, double dt_s) {
    insertion_wait_s_ += static_cast<double>(pending) * dt_s;
  }
  // The zone's law over the step that starts at t_s: whether it imposed the congested
  // speed limit. Counted when t_s lies in the congested window.
  void AddZoneState(double t_s, bool at_congested_limit);
  // The congested window [start, end) (s); default: none.
  void SetCongestedWindow(double start_s, double end_s) {
    window_start_ = start_s;
    window_end_ = end_s;
  }
  // Rows over `duration_s` of simulated time (> 0).
  RunMetrics Finish(double duration_s) const;

 private:
  int64_t samples_ = 0, crossings_ = 0, crossings_up_ = 0, crossings_mid_ = 0,
          crossings_window_ = 0, zone_window_steps_ = 0, zone_congested_steps_ = 0;
  double window_start_ = 0.0, window_end_ = 0.0;
  double distance_m_ = 0.0, time_s_ = 0.0, fuel_mg_ = 0.0, pfm_gal_ = 0.0, insertion_wait_s_ = 0.0;
  EnergyModel energy_model_ = EnergyModel::kHbefa3;
  // Per probe: the first time a crossing vehicle was downstream, the last time one was
  // upstream (crossing-interval throughput).
  std::array<double, 3> first_down_s_ = {std::numeric_limits<double>::infinity(),
                                         std::numeric_limits<double>::infinity(),
                                         std::numeric_limits<double>::infinity()};
  std::array<double, 3> last_up_s_ = {-std::numeric_limits<double>::infinity(),
                                      -std::numeric_limits<double>::infinity(),
                                      -std::numeric_limits<double>::infinity()};
  // Welford's running mean and M2 of the sampled speeds (numerically stable std).
  double mean_ = 0.0, m2_ = 0.0;
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_METRICS_H_
