// One road of the PDE-ODE model (DESIGN.md section 3), split MuJoCo-style into an
// immutable RoadModel (geometry, speed-limit zones, boundary kinds, numerics) and a
// mutable RoadData (densities, AVs, counters, time). Everything is SI.
#ifndef VSL_SRC_MODEL_ROAD_H_
#define VSL_SRC_MODEL_ROAD_H_

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace vsl::model {

enum class UpstreamBoundary { kFree, kInflow };
enum class DownstreamBoundary { kFree, kOpen };

// Law of a dynamic bottleneck zone (the paper's simulated weaving area: the zone's speed
// is read off a fundamental diagram of the zone's mean density). Piecewise linear:
//   gamma_z(rho_bar) = speed_limit                         for rho_bar <= onset,
//                    = linear down to congested_speed_limit at rho_bar = full,
//                    = congested_speed_limit                for rho_bar >= full.
// Or tabulated (issue 25: the authors' law V_BN = c v_e(k) as `vsl calibrate` writes it,
// docs/theory.md "The authors' zone law in the PDE"): with table_density_veh_per_m
// non-empty, gamma_z is the linear interpolation of the points (table_density[i],
// table_speed[i]) (densities strictly increasing), held constant beyond the first and the
// last point; the three numbers above are then unused.
struct DynamicZoneLaw {
  double onset_density_veh_per_m = 0.0;
  double full_density_veh_per_m = 0.0;
  double congested_speed_limit_mps = 0.0;
  std::vector<double> table_density_veh_per_m;
  std::vector<double> table_speed_mps;
  bool tabulated() const { return !table_density_veh_per_m.empty(); }
};

struct ZoneSpec {
  double start_m = 0.0;
  double end_m = 0.0;
  double speed_limit_mps = 0.0;
  bool dynamic = false;
  DynamicZoneLaw law;  // used when dynamic
};

// Specification of one road: what a config describes. Validate() throws vsl::InputError
// naming the offending value (keys as in DESIGN.md section 5).
struct RoadSpec {
  double length_m = 3000.0;
  int cells = 400;
  double rho_max_veh_per_m = 0.4;
  double speed_limit_mps = 30.0;
  std::vector<ZoneSpec> zones;  // later zones override earlier ones
  UpstreamBoundary upstream = UpstreamBoundary::kFree;
  double inflow_veh_per_s = 0.0;
  DownstreamBoundary downstream = DownstreamBoundary::kFree;
  double cfl = 0.9;
  // Faces (positions, m) at which cumulative crossings are counted, e.g. the downstream
  // end of the bottleneck zone for throughput. Snapped to the nearest cell face.
  std::vector<double> probes_m;
  void Validate() const;
};

// Immutable per-road model built from a validated spec.
struct RoadModel {
  int cells = 0;
  double length_m = 0.0;
  double dx = 0.0;
  double rho_max = 0.0;
  double cfl = 0.9;
  UpstreamBoundary upstream = UpstreamBoundary::kFree;
  DownstreamBoundary downstream = DownstreamBoundary::kFree;
  std::vector<double> gamma;  // static speed limit per cell (zones applied)
  struct DynamicZone {
    int first_cell = 0;  // inclusive
    int last_cell = 0;   // exclusive
    double speed_limit_mps = 0.0;
    DynamicZoneLaw law;
  };
  std::vector<DynamicZone> dynamic_zones;
  std::vector<int> probe_faces;  // face index in [0, cells]; face j is left of cell j
  double CellCentre(int j) const { return (j + 0.5) * dx; }
};
RoadModel BuildRoadModel(const RoadSpec& spec);

// One AV (moving bottleneck). Target speed V(y) = min(max_speed_mps, target profile at y).
// Flux-constraint law of an AV (DESIGN.md section 3, issue 16): kAlpha, the paper's
// F_alpha with `alpha` (several lanes, traffic passes the AV); kCarFollowing, one lane
// (nobody passes): the AV's platoon flows at w / (jam_spacing_m + w time_headway_s)
// (flux.h, CarFollowingAlpha).
enum class AvLaw { kAlpha, kCarFollowing };

struct AvState {
  double position_m = 0.0;
  double max_speed_mps = std::numeric_limits<double>::infinity();
  double alpha = 0.6;
  AvLaw law = AvLaw::kAlpha;
  double jam_spacing_m = 7.0;   // s0 + vehicle length (kCarFollowing)
  double time_headway_s = 1.2;  // T (kCarFollowing)
  bool on_road = true;          // false once it left at the downstream end
  double speed_mps = 0.0;       // last speed used, dy/dt
  int64_t id = 0;
};

struct RoadData {
  double t = 0.0;
  std::vector<double> rho;    // cell averages, veh/m
  std::vector<double> gamma;  // current speed limit per cell (dynamic zones update it)
  std::vector<AvState> avs;   // kept sorted by position is NOT required
  // Target-speed profile for AVs, one value per cell (m/s); empty = no profile (AVs use
  // their own max_speed_mps). +inf = no target at that cell.
  std::vector<double> target_speed;
  double inflow_veh_per_s = 0.0;  // upstream demand (upstream = inflow), may change in time
  // Counters (veh). Mass balance: mass(t) - mass(0) = cum_inflow - cum_outflow, and
  // cum_inflow counts what entered the road; the queue holds demand not yet admitted:
  // cum_demand = cum_inflow + queue.
  double queue_veh = 0.0;
  double cum_demand_veh = 0.0;
  double cum_inflow_veh = 0.0;
  double cum_outflow_veh = 0.0;
  std::vector<double> cum_probe_veh;     // per probe face
  double total_travel_time_veh_s = 0.0;  // integral of rho dx dt
  double total_distance_veh_m = 0.0;     // integral of q dx dt
  int64_t steps = 0;
  double Mass(double dx) const;
};
RoadData InitRoadData(const RoadModel& m, const std::vector<double>& initial_rho);

}  // namespace vsl::model

#endif  // VSL_SRC_MODEL_ROAD_H_
