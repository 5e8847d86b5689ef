// One SUMO run of the scenario (scenario.h) through libsumo, SUMO's C++ library: the zone
// law is applied before every step, every vehicle is sampled after it (metrics, Edie
// cells, the planner's simulated measurements), and the AVs are driven towards the
// target speed at their position.
//
// AV control law (paper, "Vehicle Controllers": the AV receives the target speed and
// keeps its own safe car following). The AV vType is IDM like the humans; with targets
// set, before every step each AV on the road gets
//   desired speed  v0 = max(target(x), av.min_target_speed_mps)   (Vehicle::setMaxSpeed;
//                  SUMO's IDM then uses min(v0, speed limit) as its desired speed), and
//   time headway   T = av.tau_by_gap_s[max_headway(x)]            (Vehicle::setTau),
// where target(x) is linear between the plan's grid points (constant beyond) and
// max_headway(x) is the setting of the grid point at or upstream of x. The IDM's
// interaction term and SUMO's safe-speed check stay in force, so the AV never closes a gap
// unsafely; its deceleration is bounded by the vType's decel (b), so a lower target is
// approached at most at b, and the plan's own deceleration ramp (buffer_design.h, a_d) is
// gentler than that. Without targets (or with --controller none) the AVs are humans.
//
// libsumo runs one simulation per process: constructing a second Microsim while one is
// alive throws std::logic_error. Runs in sequence are fine (the destructor closes SUMO).
#ifndef VSL_SRC_MICROSIM_MICROSIM_H_
#define VSL_SRC_MICROSIM_MICROSIM_H_

#include <cstdint>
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
};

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

// Counts of the run besides the metrics.
struct RunCounts {
  int64_t departed = 0;       // vehicles inserted
  int64_t arrived = 0;        // vehicles that left at the downstream end
  int64_t pending_end = 0;    // demand still waiting for insertion at the end (SUMO queue)
  int64_t pending_max = 0;    // largest insertion backlog seen (sampled every interval)
  int64_t avs = 0;            // AVs inserted
  int64_t control_calls = 0;  // libsumo setMaxSpeed / setTau calls for the AVs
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
  const MicrosimOptions& options() const { return opts_; }

 private:
  struct Vehicle {
    double x = 0.0;  // corridor position after the last step
    bool is_av = false;
    int av_index = -1;
    double set_speed = -1.0;  // last values sent (AVs), to skip redundant calls
    int set_gap = -1;
    uint64_t seen = 0;
  };
  double Position(const std::string& id) const;
  void ControlAvs();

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
  std::vector<AvPing> pings_;
  // AV samples: (frame, av_index, x, v).
  struct AvSample {
    uint32_t frame;
    uint32_t av;
    double x, v;
  };
  std::vector<AvSample> av_samples_;
  std::vector<double> av_frame_t_;
  TargetProfile targets_;
  bool has_targets_ = false;
  bool control_dirty_ = false;  // targets changed or cleared: resend to every AV
};

}  // namespace vsl::microsim

#endif  // VSL_SRC_MICROSIM_MICROSIM_H_
